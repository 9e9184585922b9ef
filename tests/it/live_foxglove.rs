//! The live view seen by Foxglove's own WebSocket client: a real-time `sim` served live is
//! watched by `scripts/foxglove_live_client.js` (npm `@foxglove/ws-protocol`, protobuf
//! decoded with npm `protobufjs` from the advertised descriptors), every message it
//! receives is checked against Foxglove's official schemas (protobuf descriptors of PyPI
//! `foxglove-schemas-protobuf`, JSON schemas of npm `@foxglove/schemas`) and its advertised
//! one, the messages are the recording's, byte for byte, drones carry their config names; a client that stops
//! reading loses its oldest messages, counted, and holds up nobody.
//!
//! The client test needs the tools of `common::foxglove_tools` (skips without them outside
//! CI).

use std::collections::{BTreeSet, HashMap};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::common::foxglove_tools::{
    export_schemas, schemas_package, tools_available, ws_client_modules,
};
use crate::common::hex::hex;
use crate::common::proto_json::JsonView;

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::live::{LiveOptions, LiveServer};
use flockd::record::view::topics as view_topics;
use flockd::record::RecordingReader;

fn script(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(name)
}

#[test]
fn foxglove_client_watches_a_live_sim_and_its_messages_validate() {
    let package = schemas_package();
    let modules = ws_client_modules();
    let ws_protocol = modules.join("@foxglove/ws-protocol");
    let protobufjs = modules.join("protobufjs");
    if !tools_available("live_foxglove", &[package.clone(), ws_protocol, protobufjs]) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(3);
    config.flocking.k = 2;
    let server =
        LiveServer::start("127.0.0.1:0".parse().unwrap(), &LiveOptions::default()).unwrap();
    let url = format!("ws://{}", server.local_addr());
    let pose_topic = view_topics::drone_pose("cf2");
    let status_topic = view_topics::drone_status("cf1");
    let topics = [
        view_topics::TF,
        view_topics::SCENE,
        pose_topic.as_str(),
        view_topics::LOG,
        status_topic.as_str(),
    ];
    let received = dir.path().join("live.jsonl");
    let client = Command::new("node")
        .env("NODE_PATH", &modules)
        .arg(script("foxglove_live_client.js"))
        .arg(&url)
        .arg(&received)
        .arg("3")
        .arg("120")
        .args(topics)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The flight starts once the client is connected, so it sees the first phases' logs.
    let feed = server.feed();
    for _ in 0..1000 {
        if feed.stats().clients > 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(feed.stats().clients, 1, "the client never connected");

    let recording = dir.path().join("flight.mcap");
    let report = run_sim(
        &config,
        &SimOptions {
            mission_s: Some(1.0),
            realtime: true,
            record: Some(recording.clone()),
            live: Some(feed),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(report.finished);
    let out = client.wait_with_output().unwrap();
    let stats = server.stop();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "client: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(summary["server"], "flockd");
    assert!(
        summary["statuses"].as_array().unwrap().is_empty(),
        "{summary}"
    );
    let advertised: BTreeSet<&str> = summary["advertised"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    // The recorded topics are served as well as the view.
    for t in ["/station/events", "/mocap/frames", "/station/inputs"] {
        assert!(advertised.contains(t), "{advertised:?}");
    }
    assert_eq!(stats.clients, 1);
    assert!(stats.messages_sent >= 15, "{stats:?}");

    // Foxglove's official schemas accept every message of a Foxglove type; those are
    // protobuf.
    let schemas = dir.path().join("schemas.json");
    export_schemas(&package, &schemas);
    let check = Command::new("python3")
        .arg(script("check_foxglove_live.py"))
        .arg(&received)
        .arg(&schemas)
        .output()
        .unwrap();
    let check_out = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "{check_out}\n{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let checked: serde_json::Value =
        serde_json::from_str(check_out.lines().last().unwrap()).unwrap();
    for name in [
        "foxglove.FrameTransforms",
        "foxglove.SceneUpdate",
        "foxglove.PoseInFrame",
        "foxglove.Log",
        "flockd.DroneStatus",
    ] {
        assert!(
            checked["validated"][name].as_u64().unwrap_or(0) >= 3,
            "{name}: {checked}"
        );
    }

    // Each live message is a recorded one: same topic, log time, encoding and bytes.
    let reader = RecordingReader::open(&recording).unwrap();
    let view = JsonView::of(&reader);
    let mut recorded: HashMap<(String, u64), Vec<&flockd::record::RecordedMessage>> =
        HashMap::new();
    for t in topics {
        for m in reader.messages_on(t) {
            recorded
                .entry((t.to_string(), m.log_time_ns))
                .or_default()
                .push(m);
        }
    }
    let lines = std::fs::read_to_string(&received).unwrap();
    let mut children = BTreeSet::new();
    for line in lines.lines() {
        let m: serde_json::Value = serde_json::from_str(line).unwrap();
        let topic = m["topic"].as_str().unwrap().to_string();
        let log_time: u64 = m["logTimeNs"].as_str().unwrap().parse().unwrap();
        let data = hex(m["dataHex"].as_str().unwrap());
        let channel = reader.channel(&topic).unwrap();
        assert_eq!(m["encoding"], channel.message_encoding, "{topic}");
        let same = recorded
            .get(&(topic.clone(), log_time))
            .and_then(|r| r.iter().find(|r| r.data == data));
        let Some(same) = same else {
            panic!("{topic} at {log_time}: {} not recorded", m["message"]);
        };
        if topic == view_topics::TF {
            assert_eq!(channel.message_encoding, "protobuf");
            for t in view.json(same)["transforms"].as_array().unwrap() {
                children.insert(t["child_frame_id"].as_str().unwrap().to_string());
            }
            // protobufjs decoded the same transforms from the advertised descriptors.
            let live = m["message"]["transforms"].as_array().unwrap();
            assert_eq!(
                live.len(),
                view.json(same)["transforms"].as_array().unwrap().len()
            );
        }
    }
    let names: BTreeSet<String> = config.drones.iter().map(|d| d.name.clone()).collect();
    assert!(
        !children.is_empty() && children.is_subset(&names),
        "{children:?}"
    );
}

/// A raw `foxglove.websocket.v1` client that subscribes to `topic` and never reads again.
fn stalled_client(url: &str, topic: &str, rt: &tokio::runtime::Runtime) -> impl Sized {
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    use tokio_tungstenite::tungstenite::Message;
    rt.block_on(async {
        let mut request = url.into_client_request().unwrap();
        request.headers_mut().insert(
            "sec-websocket-protocol",
            flockd::live::protocol::SUBPROTOCOL.parse().unwrap(),
        );
        let host = url.trim_start_matches("ws://");
        let stream = tokio::net::TcpStream::connect(host).await.unwrap();
        let (mut ws, response) = tokio_tungstenite::client_async(request, stream)
            .await
            .unwrap();
        assert_eq!(
            response.headers()["sec-websocket-protocol"],
            flockd::live::protocol::SUBPROTOCOL
        );
        loop {
            let Some(Ok(Message::Text(text))) = ws.next().await else {
                panic!("the server closed before advertising {topic}");
            };
            let v: serde_json::Value = serde_json::from_str(text.as_str()).unwrap();
            if v["op"] != "advertise" {
                continue;
            }
            if let Some(c) = v["channels"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["topic"] == topic)
            {
                let subscribe = serde_json::json!({"op": "subscribe",
                    "subscriptions": [{"id": 9, "channelId": c["id"]}]});
                ws.send(Message::text(subscribe.to_string())).await.unwrap();
                return ws;
            }
        }
    })
}

#[test]
fn a_client_that_stops_reading_loses_its_oldest_messages_counted() {
    let server = LiveServer::start(
        "127.0.0.1:0".parse().unwrap(),
        &LiveOptions {
            client_queue: 8,
            ..LiveOptions::default()
        },
    )
    .unwrap();
    let feed = server.feed();
    let channel = feed.add_channel("/big", "json", "flockd.Big", "{}".into(), "jsonschema");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let url = format!("ws://{}", server.local_addr());
    let _client = stalled_client(&url, "/big", &rt);
    while !feed.has_subscribers(channel) {
        std::thread::sleep(Duration::from_millis(5));
    }
    // 256 MiB for a client that reads nothing: far more than the socket buffers hold.
    let payload = vec![b'7'; 1 << 20];
    for i in 0..256 {
        feed.publish(channel, i, &payload);
    }
    let stats = server.stop();
    assert!(stats.messages_dropped > 0, "{stats:?}");
    assert!(
        stats.messages_sent + stats.messages_dropped <= 256,
        "{stats:?}"
    );
}

#[test]
fn a_client_without_the_foxglove_subprotocol_is_refused() {
    let server =
        LiveServer::start("127.0.0.1:0".parse().unwrap(), &LiveOptions::default()).unwrap();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let addr = server.local_addr();
    let refused = rt.block_on(async {
        let stream = tokio::net::TcpStream::connect(addr).await.unwrap();
        tokio_tungstenite::client_async(format!("ws://{addr}"), stream).await
    });
    let e = refused.expect_err("a plain WebSocket client was accepted");
    assert!(e.to_string().contains("400"), "{e}");
    assert_eq!(server.stop().clients, 0);
}

#[test]
fn an_address_in_use_is_an_error_naming_it() {
    let first = LiveServer::start("127.0.0.1:0".parse().unwrap(), &LiveOptions::default()).unwrap();
    let e = LiveServer::start(first.local_addr(), &LiveOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains(&first.local_addr().to_string()),
        "{e}"
    );
}

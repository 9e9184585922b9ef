//! Three `ZenohBus` stations in one process over loopback TCP (explicit endpoints, multicast
//! off): they find each other whatever order they open in, see each other join, exchange
//! messages in order without hearing their own, ignore payloads that break the documented
//! format, and see a dropped station leave.

use flockd::drive::zenoh_bus::{keys, ZenohBus};
use flockd::swarm::bus::{BusEvent, SwarmBus, SwarmBusError};
use flockd::swarm::messages::{SwarmBody, SwarmCommand, SwarmMessage};
use zenoh::Wait;

use crate::common::zenoh::{endpoint, free_port, joined_all, peer, receive_until, states};

fn messages(events: &[BusEvent]) -> Vec<&SwarmMessage> {
    events
        .iter()
        .filter_map(|e| match e {
            BusEvent::Message(m) => Some(m),
            _ => None,
        })
        .collect()
}

#[test]
fn three_stations_meet_exchange_in_order_and_see_one_leave() {
    let (pa, pb) = (free_port(), free_port());
    // b opens first and connects to a, which is not there yet: the link is retried.
    let mut b = ZenohBus::open_with(&peer("w", "b", Some(pb), &[pa])).unwrap();
    let mut a = ZenohBus::open_with(&peer("w", "a", Some(pa), &[])).unwrap();
    let mut c = ZenohBus::open_with(&peer("w", "c", None, &[pa, pb])).unwrap();

    let seen_a = receive_until(&mut a, |e| joined_all(e, &["b", "c"]));
    assert!(joined_all(&seen_a, &["b", "c"]), "a saw {seen_a:?}");
    let seen_b = receive_until(&mut b, |e| joined_all(e, &["a", "c"]));
    assert!(joined_all(&seen_b, &["a", "c"]), "b saw {seen_b:?}");
    let seen_c = receive_until(&mut c, |e| joined_all(e, &["a", "b"]));
    assert!(joined_all(&seen_c, &["a", "b"]), "c saw {seen_c:?}");
    for seen in [&seen_a, &seen_b, &seen_c] {
        assert!(messages(seen).is_empty(), "nothing was sent yet: {seen:?}");
    }

    // Stations learn of each other from their tokens before they hear any message; a
    // message can still be published before a subscriber's declaration reached the
    // sender, so publish until the first one lands, then a numbered run.
    let first = |bus: &mut ZenohBus, other: &mut ZenohBus| {
        let got = receive_until(other, |e| {
            let _ = bus.publish(&states("w", bus.link().station(), 0, &["cf1"]));
            !messages(e).is_empty()
        });
        assert!(!messages(&got).is_empty(), "nothing arrived: {got:?}");
    };
    first(&mut a, &mut b);
    first(&mut a, &mut c);
    b.receive();
    c.receive();
    let names = ["cf1", "cf2", "cf3"];
    for seq in 1..=50 {
        a.publish(&states("w", "a", seq, &names)).unwrap();
    }
    let land = SwarmMessage {
        swarm: "w".into(),
        station: "b".into(),
        sent_at: 1.0,
        seq: 0,
        body: SwarmBody::Command {
            command: SwarmCommand::Land,
            reason: "operator on b".into(),
        },
    };
    b.publish(&land).unwrap();

    // Late copies of the probe (seq 0) may still arrive: the numbered run starts at 1.
    let numbered = |events: &[BusEvent]| -> Vec<SwarmMessage> {
        messages(events)
            .into_iter()
            .filter(|m| m.station == "a" && m.seq >= 1)
            .cloned()
            .collect()
    };
    let at_c = receive_until(&mut c, |e| {
        numbered(e).len() == 50 && messages(e).contains(&&land)
    });
    let from_a = numbered(&at_c);
    assert_eq!(
        from_a.iter().map(|m| m.seq).collect::<Vec<_>>(),
        (1..=50).collect::<Vec<_>>(),
        "a's messages at c, in sending order"
    );
    assert_eq!(from_a[7], states("w", "a", 8, &names), "decoded as sent");
    assert!(messages(&at_c).contains(&&land));
    let at_b = receive_until(&mut b, |e| numbered(e).len() == 50);
    assert_eq!(numbered(&at_b).len(), 50, "b hears a's run");
    assert!(messages(&at_b).iter().all(|m| m.station == "a"));
    let at_a = receive_until(&mut a, |e| !messages(e).is_empty());
    assert_eq!(
        messages(&at_a),
        vec![&land],
        "a hears b's command, never itself"
    );

    let traffic = a.traffic();
    assert!(traffic.sent_messages >= 52, "{traffic:?}");
    assert!(traffic.sent_bytes > 50 * 100, "{traffic:?}");
    assert_eq!(traffic.received_messages, 1, "{traffic:?}");
    assert!(c.traffic().received_bytes > 0);

    drop(c);
    let left_a = receive_until(&mut a, |e| e.contains(&BusEvent::StationLeft("c".into())));
    assert!(
        left_a.contains(&BusEvent::StationLeft("c".into())),
        "{left_a:?}"
    );
    let left_b = receive_until(&mut b, |e| e.contains(&BusEvent::StationLeft("c".into())));
    assert!(
        left_b.contains(&BusEvent::StationLeft("c".into())),
        "{left_b:?}"
    );
    // a and b still talk.
    a.publish(&states("w", "a", 51, &names)).unwrap();
    let after = receive_until(&mut b, |e| messages(e).iter().any(|m| m.seq == 51));
    assert!(messages(&after).iter().any(|m| m.seq == 51), "{after:?}");
}

#[test]
fn payloads_that_break_the_format_are_counted_not_delivered() {
    let pa = free_port();
    let mut a = ZenohBus::open_with(&peer("w", "a", Some(pa), &[])).unwrap();
    let mut config = zenoh::Config::default();
    config
        .insert_json5("listen/endpoints", "[\"tcp/127.0.0.1:0\"]")
        .unwrap();
    config
        .insert_json5("connect/endpoints", &format!("[\"{}\"]", endpoint(pa)))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let raw = zenoh::open(config).wait().unwrap();
    let token = raw
        .liveliness()
        .declare_token(keys::presence_key("w", "x"))
        .wait()
        .unwrap();
    let joined = receive_until(&mut a, |e| joined_all(e, &["x"]));
    assert!(joined_all(&joined, &["x"]), "{joined:?}");

    let put = |key: String, payload: Vec<u8>| raw.put(key, payload).wait().unwrap();
    let valid = |station: &str| serde_json::to_vec(&states("w", station, 3, &["cf9"])).unwrap();
    let bad = [
        (keys::message_key("w", "x", "states"), b"{not json".to_vec()),
        // Contents of station y on station x's key.
        (keys::message_key("w", "x", "states"), valid("y")),
        // A states message on the phase topic.
        (keys::message_key("w", "x", "phase"), valid("x")),
        // Another swarm's message on this swarm's key.
        (
            keys::message_key("w", "x", "states"),
            serde_json::to_vec(&states("other", "x", 3, &["cf9"])).unwrap(),
        ),
        // Someone publishing as this very station.
        (keys::message_key("w", "a", "states"), valid("a")),
    ];
    let n_bad = bad.len() as u64;
    // Publish until the first valid message arrives (the subscription reached `raw`), then
    // the bad ones and a last valid one: only valid messages come through.
    let first = receive_until(&mut a, |e| {
        put(keys::message_key("w", "x", "states"), valid("x"));
        !messages(e).is_empty()
    });
    assert!(!messages(&first).is_empty());
    let rejected_before = a.traffic().rejected;
    assert_eq!(rejected_before, 0);
    for (key, payload) in bad {
        put(key, payload);
    }
    let mut last = states("w", "x", 4, &["cf9"]);
    last.seq = 99;
    put(
        keys::message_key("w", "x", "states"),
        serde_json::to_vec(&last).unwrap(),
    );
    let got = receive_until(&mut a, |e| messages(e).iter().any(|m| m.seq == 99));
    assert!(
        messages(&got)
            .iter()
            .all(|m| m.station == "x" && m.swarm == "w"),
        "{got:?}"
    );
    assert!(messages(&got).iter().any(|m| m.seq == 99));
    // Order per sender holds, so every bad payload was judged before the last message.
    assert_eq!(a.traffic().rejected, n_bad, "{:?}", a.traffic());

    drop(token);
    let left = receive_until(&mut a, |e| e.contains(&BusEvent::StationLeft("x".into())));
    assert!(
        left.contains(&BusEvent::StationLeft("x".into())),
        "{left:?}"
    );
}

#[test]
fn a_station_publishes_only_its_own_messages_and_names_stay_plain() {
    let mut a = ZenohBus::open_with(&peer("w", "a", None, &[])).unwrap();
    let e = a.publish(&states("w", "b", 0, &["cf1"])).unwrap_err();
    assert!(matches!(e, SwarmBusError::Transport { .. }), "{e}");
    assert!(e.to_string().contains("\"w/b\""), "{e}");
    let e = a.publish(&states("v", "a", 0, &["cf1"])).unwrap_err();
    assert!(e.to_string().contains("\"v/a\""), "{e}");
    for (swarm, station) in [("w", "a/b"), ("w*", "a"), ("w", "")] {
        let e = ZenohBus::open_with(&peer(swarm, station, None, &[]))
            .err()
            .expect("refused");
        assert!(matches!(e, SwarmBusError::Config(_)), "{e}");
    }
}

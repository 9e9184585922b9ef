//! The station core is a deterministic function of its inputs: a `flockd sim` recording
//! holds the core's inputs per step (`/station/inputs`, batches of steps, with the steps'
//! mocap frames on `/mocap/frames` before them) and its events (`/station/events`); stepping a fresh core on the same 1 ms grid with the recorded inputs
//! reproduces every recorded event (plans, setpoints, phases) exactly.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimFault, SimOptions, STEP};
use flockd::model::MocapFrame;
use flockd::record::names::strip_names;
use flockd::record::topics::{STATION_DRIVER as DRIVER_TOPIC, STATION_INPUTS as INPUTS_TOPIC};
use flockd::record::{topics, InputsBatch, RecordingReader};
use flockd::station::{Station, StationInputs, StationOptions};

struct RecordedInputs {
    t: f64,
    inputs: StationInputs,
    /// Plan requests answered in the step.
    plan_answers: Vec<u64>,
}

#[test]
fn recorded_inputs_replay_to_identical_events() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let config = FlockdConfig::default_config().unwrap();
    let options = SimOptions {
        mission_s: Some(2.0),
        record: Some(path.clone()),
        // A failsafe in the middle, so replay covers one too.
        faults: vec![SimFault::MocapOutage {
            drone: 4,
            from_s: 5.0,
            to_s: 6.0,
        }],
        ..SimOptions::default()
    };
    let report = run_sim(&config, &options).unwrap();
    assert!(report.finished);
    assert_eq!(report.recording.as_deref(), Some(path.as_path()));

    let rec = RecordingReader::open(&path).unwrap();
    assert!(rec.is_complete());
    let driver: serde_json::Value = rec
        .messages_on(DRIVER_TOPIC)
        .next()
        .unwrap()
        .decode()
        .unwrap();
    assert_eq!(driver["step_s"], STEP.as_secs_f64());
    let mut inputs: Vec<RecordedInputs> = Vec::new();
    let mut frames: Vec<MocapFrame> = Vec::new();
    for m in rec.messages() {
        if &*m.topic == topics::MOCAP_FRAMES {
            frames.push(m.decode_frame().unwrap());
        } else if &*m.topic == INPUTS_TOPIC {
            // Batches of steps, written after the steps' frames (in step order).
            let steps = InputsBatch::decode(&m.encoding, m.now, &m.data).unwrap();
            let mut step_frames = std::mem::take(&mut frames).into_iter();
            for (at, step) in steps {
                assert_eq!(at.as_secs_f64(), step.t);
                let mut inputs_of_step = step.inputs;
                let n = step.mocap_frames.unwrap() as usize;
                inputs_of_step.mocap = step_frames.by_ref().take(n).collect();
                assert_eq!(
                    inputs_of_step.mocap.len(),
                    n,
                    "frames of the step at {}",
                    step.t
                );
                inputs.push(RecordedInputs {
                    t: step.t,
                    inputs: inputs_of_step,
                    plan_answers: step.plan_answers,
                });
            }
            assert!(step_frames.next().is_none(), "frames of no step");
        }
    }
    // The recording names the drones beside their indices; the core's events do not.
    let recorded: Vec<serde_json::Value> = rec
        .messages_on(topics::STATION_EVENTS)
        .map(|m| {
            let mut v = m.decode().unwrap();
            strip_names(&mut v);
            v
        })
        .collect();
    assert!(recorded.len() > 500, "{} events", recorded.len());
    assert!(rec.messages_on(topics::MOCAP_FRAMES).count() > 500);
    let packets: usize = rec
        .messages_on(&topics::radio_packets("radio0"))
        .map(|m| m.decode_packet_batch().unwrap().packets.len())
        .sum();
    assert!(packets > 5000, "{packets} packets");

    // The recording carries the config the run used (here with the shortened mission).
    let run = rec.require_run_info().unwrap();
    assert_eq!(run.driver, "sim");
    let recorded_config = FlockdConfig::from_toml_str(&run.config_toml, "recording").unwrap();
    assert_eq!(recorded_config.flight.mission_duration_s, 2.0);
    let mut station = Station::new(
        &recorded_config.station_config().unwrap(),
        StationOptions::default(),
    )
    .unwrap();
    // Plans are inputs too: the recording says in which step each request was answered,
    // and the planner computes the answer again from the request.
    let mut planner = station.planner().unwrap();
    let mut asked = std::collections::VecDeque::new();
    let mut answered = 0;
    let mut replayed = Vec::new();
    let mut next = inputs.into_iter().peekable();
    let end_ms = (report.sim_time_s * 1000.0).round() as u64;
    for ms in 0..=end_ms {
        let now = Duration::from_millis(ms);
        let mut input = StationInputs::default();
        if next
            .peek()
            .is_some_and(|r| (r.t * 1000.0).round() as u64 == ms)
        {
            let r = next.next().unwrap();
            input = r.inputs;
            for id in r.plan_answers {
                let request: flockd::station::PlanRequest = asked.pop_front().unwrap();
                assert_eq!(request.id, id, "answers come in request order");
                input.plans.push(planner.answer(&request));
                answered += 1;
            }
        }
        let out = station.step(now, input);
        asked.extend(out.plan_request.clone());
        replayed.extend(out.events.iter().map(|e| serde_json::to_value(e).unwrap()));
        if out.finished {
            break;
        }
    }
    for (i, (a, b)) in replayed.iter().zip(&recorded).enumerate() {
        assert_eq!(a, b, "event {i} differs");
    }
    assert_eq!(replayed.len(), recorded.len());
    assert!(answered > 5, "{answered} plans answered");
    assert!(next.next().is_none(), "inputs left over");
}

//! Capture middleware records every packet with its decoded kind; the replay mocap source
//! gives recorded frames back at their times.

use std::time::Duration;

use flockd::config::FlockdConfig;
use flockd::mocap::replay::ReplayMocapSource;
use flockd::mocap::MocapSource;
use flockd::record::{topics, PacketDirection, Recorder, RecordingReader};
use flockd::transport::capture::{drain, new_log, CaptureTransport};
use flockd::transport::{
    Ack, Destination, RadioAddress, SendOutcome, Transport, TransportError, TransportStats,
};

use crate::common::hex::hex;
use crate::common::mocap::moving_frame;

/// Acks every unicast with a fixed downlink; broadcasts are unacked.
struct Echo;

impl Transport for Echo {
    fn name(&self) -> &str {
        "echo"
    }
    fn budget_packets_per_s(&self) -> f64 {
        1000.0
    }
    fn send(
        &mut self,
        _: Duration,
        d: Destination,
        p: &[u8],
    ) -> Result<SendOutcome, TransportError> {
        if p.len() > 31 {
            return Err(TransportError::PacketTooLong { len: p.len() });
        }
        Ok(match d {
            Destination::Broadcast => SendOutcome::Broadcast,
            Destination::Unicast(_) => SendOutcome::Acked(Ack {
                retries: 2,
                downlink: Some(vec![0xFF, 0x01, 0x02]),
                ..Default::default()
            }),
        })
    }
    fn stats(&self) -> TransportStats {
        TransportStats::default()
    }
}

#[test]
fn capture_records_every_packet_with_kind_and_outcome() {
    let log = new_log();
    let mut radio = CaptureTransport::new(Echo, "radio0", log.clone());
    // A full-state setpoint (the README's example packet).
    let full_state = hex("7c0600000000e803000000000000000000000000000000c0000000000000");
    let address = RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, 0x01]);
    let t = Duration::from_millis(5);
    radio
        .send(t, Destination::Unicast(address), &full_state)
        .unwrap();
    radio.send(t, Destination::Broadcast, &[0x3c]).unwrap();
    assert!(radio.send(t, Destination::Broadcast, &[0u8; 40]).is_err());

    let records = drain(&log);
    assert!(drain(&log).is_empty(), "drain empties the log");
    // Up, its downlink, the broadcast, the failed send.
    assert_eq!(records.len(), 4);
    let (at, up) = &records[0];
    assert_eq!(*at, t);
    assert_eq!(up.direction, PacketDirection::Up);
    assert_eq!(up.address, "e7e7e7e701");
    assert_eq!(
        up.bytes_hex,
        "7c0600000000e803000000000000000000000000000000c0000000000000"
    );
    assert!(!up.kind.starts_with("unknown"), "{}", up.kind);
    assert_eq!(up.outcome, "acked");
    assert_eq!(up.retries, Some(2));
    let down = &records[1].1;
    assert_eq!(down.direction, PacketDirection::Down);
    assert_eq!(down.bytes_hex, "ff0102");
    assert_eq!(records[2].1.outcome, "broadcast");
    assert_eq!(records[2].1.address, "broadcast");
    assert!(
        records[3].1.outcome.starts_with("error:"),
        "{}",
        records[3].1.outcome
    );
    assert!(
        records[3].1.kind.starts_with("unknown"),
        "{}",
        records[3].1.kind
    );
}

#[test]
fn replay_mocap_source_delivers_recorded_frames_on_time() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frames.mcap");
    let config = FlockdConfig::default_config().unwrap();
    let mut rec = Recorder::create(&path, &config).unwrap();
    for i in 0..50 {
        rec.write_typed(
            topics::MOCAP_FRAMES,
            Duration::from_millis(10 * i),
            &moving_frame(i),
        )
        .unwrap();
    }
    rec.finish().unwrap();
    let reader = RecordingReader::open(&path).unwrap();
    let mut source = ReplayMocapSource::from_recording(&reader).unwrap();
    assert_eq!(source.remaining(), 50);
    let first = source.poll(Duration::from_millis(25)).unwrap();
    assert_eq!(
        first.iter().map(|f| f.frame_number).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
    assert!(source.poll(Duration::from_millis(29)).unwrap().is_empty());
    let rest = source.poll(Duration::from_secs(10)).unwrap();
    assert_eq!(rest.len(), 47);
    assert_eq!(rest.last().unwrap(), &moving_frame(49));
    assert_eq!(source.remaining(), 0);
}

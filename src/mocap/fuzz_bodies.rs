//! The bodies of the mocap fuzz targets (`scripts/fuzz/fuzz_targets/mocap_*.rs`), shared
//! with the property tests (`tests/it/mocap_fuzz_bodies.rs`) so both exercise the same code.
//!
//! Contract: each function takes arbitrary bytes, runs a decoder on them and checks its
//! invariants: no panic, errors instead of garbage, and where an encoder exists, that a
//! decoded value re-encodes to something that decodes to the same value. A violated
//! invariant panics (that is the fuzzer's signal); malformed input never does.

use std::time::Duration;

use super::config::{FrameConfig, ValidationConfig};
use super::pipeline::Pipeline;
use super::vrpn::session::Session;
use super::vrpn::wire::{self, StreamDecoder};
use super::{natnet, qualisys};

fn pipeline(defaults: super::frame_convert::SystemFrameDefaults) -> Pipeline {
    match Pipeline::new(
        "fuzz",
        &[],
        &FrameConfig::default(),
        defaults,
        &ValidationConfig::default(),
    ) {
        Ok(p) => p,
        Err(e) => panic!("default pipeline must build: {e}"),
    }
}

/// VRPN TCP stream: first byte picks the chunk size, the rest is the stream.
pub fn vrpn_stream(data: &[u8]) {
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut decoder = StreamDecoder::new();
    let mut session = Session::new(["cf1", "cf2"]);
    let _ = wire::check_cookie(stream);
    'outer: for part in stream.chunks(chunk) {
        decoder.feed(part);
        loop {
            match decoder.next_message() {
                Ok(Some(m)) => {
                    let mut again = Vec::new();
                    wire::emit_message(&mut again, &m);
                    match wire::parse_message(&again, 0) {
                        Ok(Some((back, used))) => {
                            assert_eq!(back, m, "re-encoded message differs");
                            assert_eq!(used, again.len());
                        }
                        other => panic!("re-encoded message does not parse: {other:?}"),
                    }
                    let _ = session.handle(&m);
                }
                Ok(None) => break,
                Err(_) => break 'outer,
            }
        }
    }
}

/// VRPN UDP datagram: every message, re-encoded, parses back the same; the session and
/// the pipeline take whatever comes out. The same bytes as a connection request (what a
/// server reads on its UDP port): a parsed request re-encodes to one that parses the same,
/// an error names an offset inside the input.
pub fn vrpn_datagram(data: &[u8]) {
    match wire::parse_connection_request(data) {
        Ok(request) => assert_eq!(
            wire::parse_connection_request(&wire::emit_connection_request(&request)).as_ref(),
            Ok(&request),
            "re-encoded connection request differs"
        ),
        Err(wire::VrpnWireError::BadRequest { offset, .. }) => assert!(
            offset <= data.len(),
            "request error offset {offset} outside the {}-byte input",
            data.len()
        ),
        Err(other) => panic!("a connection request error of another kind: {other}"),
    }
    let Ok(messages) = wire::parse_datagram(data) else {
        return;
    };
    let mut again = Vec::new();
    for m in &messages {
        wire::emit_message(&mut again, m);
    }
    assert_eq!(
        wire::parse_datagram(&again).ok().as_ref(),
        Some(&messages),
        "re-encoded datagram differs"
    );
    let mut session = Session::new(["cf1"]);
    let mut p = pipeline(super::vrpn::FRAME_DEFAULTS);
    for (i, m) in messages.iter().enumerate() {
        if let Ok(Some(super::vrpn::session::SessionEvent::Report {
            tracker,
            time,
            report,
        })) = session.handle(m)
        {
            let raw = super::vrpn::session::report_to_frame(
                &tracker,
                time,
                &report,
                i as u64,
                Duration::ZERO,
            );
            let _ = p.process(raw, Duration::ZERO);
        }
    }
}

/// NatNet datagram under every supported layout, through the pipeline.
pub fn natnet_datagram(data: &[u8]) {
    let names = natnet::NameTable::from([(1, "cf1".to_string())]);
    for (major, minor) in [(3, 0), (3, 1), (4, 0), (4, 1)] {
        let stream = natnet::StreamInfo {
            version: ::natnet::Version::new(major, minor, 0, 0),
            clock_hz: 1_000_000,
        };
        if let Ok(natnet::Decoded::Frame { frame, .. }) =
            natnet::decode(data, &stream, &names, Duration::from_millis(1))
        {
            let mut p = pipeline(natnet::FRAME_DEFAULTS);
            let _ = p.process(frame, Duration::from_millis(1));
        }
    }
}

/// QTM bytes through flockd's own checks (`qualisys_frame`), the path the adapter uses:
/// as a data packet payload (then the decoder and the pipeline), as one whole packet, as a
/// TCP stream cut into 7-byte reads, and as 6D settings XML. Invariants: errors name an
/// offset inside the input, and a framed packet's size field equals its length. (The
/// comparison with the `qualisys` crate's decoder lives with the fuzz target and the tests,
/// `scripts/fuzz/fuzz_targets/qualisys_oracle.rs`, so the library does not depend on it.)
pub fn qualisys_packet(data: &[u8]) {
    use super::qualisys_frame as wire;
    let names = qualisys::body_names_from_6d_xml(&String::from_utf8_lossy(data));
    match wire::parse_data(data) {
        Ok(packet) => {
            if let Some(raw) = qualisys::decode(&packet, &names, Duration::ZERO) {
                let mut p = pipeline(qualisys::FRAME_DEFAULTS);
                let _ = p.process(raw, Duration::ZERO);
            }
        }
        Err(e) => assert!(
            e.offset <= data.len(),
            "error offset outside the input: {e}"
        ),
    }
    if let Err(e) = wire::parse_packet(data) {
        assert!(
            e.offset <= data.len(),
            "error offset outside the input: {e}"
        );
    }
    let mut stream = wire::PacketAssembler::new();
    for part in data.chunks(7) {
        stream.feed(part);
        loop {
            match stream.next_packet() {
                Ok(Some(packet)) => {
                    let header = wire::parse_header(packet).ok();
                    assert_eq!(header.map(|h| h.size), Some(packet.len()), "framed size");
                    let _ = wire::parse_packet(packet);
                }
                Ok(None) => break,
                Err(_) => return,
            }
        }
    }
}

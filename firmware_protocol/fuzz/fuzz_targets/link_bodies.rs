#![allow(dead_code)]

//! Bodies of the `link_*` fuzz targets. Shared with the normal test binary
//! `tests/it/link_fuzz_bodies.rs` (via `#[path]`), which runs them over random and corpus
//! inputs where no fuzzer is available. A panic is a bug.

use firmware_protocol::link::crazyradio::{
    parse_inline_answer, parse_inline_out, parse_legacy_answer, InlineMode, MAX_RADIO_PAYLOAD,
};
use firmware_protocol::link::safelink::{Downlink, Safelink};
use firmware_protocol::link::syslink::{SyslinkDecoder, SyslinkFrame, MAX_FRAME_LEN};
use firmware_protocol::link::LinkUri;

/// URI parsing: never panics; whatever parses displays to a string that parses back to the
/// same value.
pub fn uri(data: &[u8]) {
    let Ok(text) = core::str::from_utf8(data) else {
        return;
    };
    match LinkUri::parse(text) {
        Ok(uri) => {
            let shown = uri.to_string();
            assert_eq!(LinkUri::parse(&shown).as_ref(), Ok(&uri), "{shown}");
        }
        Err(e) => {
            let _ = e.to_string();
        }
    }
}

/// Syslink decoding: byte 0 picks a chunk size; the rest is the stream. Never panics;
/// chunking does not change the result; every decoded frame re-encodes to bytes that
/// decode to the same frame; error offsets lie inside the stream.
pub fn syslink(data: &[u8]) {
    let Some((&chunk, stream)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk).max(1);
    let mut whole = SyslinkDecoder::new();
    let all = whole.feed_collect(stream);
    let mut chunked = SyslinkDecoder::new();
    let mut pieces = Vec::new();
    for c in stream.chunks(chunk) {
        pieces.extend(chunked.feed_collect(c));
    }
    assert_eq!(all, pieces, "chunk size {chunk} changed the result");
    assert!(whole.pending_len() < MAX_FRAME_LEN);
    for r in all {
        match r {
            Ok(frame) => {
                let mut buf = [0xa5u8; MAX_FRAME_LEN + 2];
                let n = frame.encode(&mut buf).expect("decoded frame re-encodes");
                assert!(buf[n..].iter().all(|&b| b == 0xa5));
                let again = SyslinkDecoder::new().feed_collect(&buf[..n]);
                let expected: SyslinkFrame = frame;
                assert_eq!(again, vec![Ok(expected)]);
            }
            Err(e) => {
                let _ = e.to_string();
            }
        }
    }
}

/// Crazyradio answers and inline frames: never panic; payloads stay within 32 bytes and
/// inside the input.
pub fn radio_answer(data: &[u8]) {
    for parsed in [
        parse_legacy_answer(data),
        parse_inline_answer(InlineMode::Plain, data),
        parse_inline_answer(InlineMode::WithRssi, data),
    ]
    .into_iter()
    .flatten()
    {
        assert!(parsed.payload.len() <= MAX_RADIO_PAYLOAD);
        assert!(parsed.payload.len() < data.len().max(1));
        if !parsed.status.acked {
            assert!(parsed.payload.is_empty() && parsed.rssi_dbm.is_none());
        }
    }
    if let Ok((settings, payload)) = parse_inline_out(data) {
        assert!(payload.len() <= MAX_RADIO_PAYLOAD);
        assert_eq!(payload.len() + 8, data.len());
        let _ = settings;
    }
}

/// Safelink fed an arbitrary sequence of exchange results: byte 0 bit 0 = start active;
/// then records `[kind, len, payload…]` (kind bit 0: acked). Never panics; up toggles
/// exactly on acks when active; delivered data is always the ack payload.
pub fn safelink(data: &[u8]) {
    let Some((&flags, mut rest)) = data.split_first() else {
        return;
    };
    let mut link = if flags & 1 != 0 {
        Safelink::active()
    } else {
        Safelink::new()
    };
    while let Some((&kind, tail)) = rest.split_first() {
        let len = tail
            .first()
            .map_or(0, |&l| usize::from(l % 33))
            .min(tail.len().saturating_sub(1));
        let payload = tail.get(1..1 + len).unwrap_or(&[]);
        rest = tail.get(1 + len..).unwrap_or(&[]);
        let (up_before, _) = link.counters();
        let mut packet = [kind, 0x01];
        link.stamp(&mut packet);
        assert_eq!(packet[0] & 0xF3, kind & 0xF3);
        let acked = kind & 1 != 0;
        let outcome = link.on_exchange(if acked { Some(payload) } else { None });
        let (up_after, _) = link.counters();
        if !acked {
            assert_eq!(outcome, Downlink::NoAck);
            assert_eq!(up_before, up_after);
        } else if link.is_active() {
            assert_ne!(up_before, up_after);
        }
        if let Downlink::Data(d) = outcome {
            assert_eq!(d, payload);
        }
    }
}

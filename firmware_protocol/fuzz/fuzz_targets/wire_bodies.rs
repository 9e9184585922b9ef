#![allow(dead_code)]

//! Bodies of the `wire_*` fuzz targets. Shared with the normal test binary
//! `tests/it/wire_fuzz_bodies.rs` (via `#[path]`), which runs them over random and corpus
//! inputs where no fuzzer is available. A panic is a bug.

use firmware_protocol::wire::{quaternion, Downlink, LogData, LogType, Uplink, MAX_PACKET};

/// Uplink parsing: never panics; errors point inside the input; whatever parses and can be
/// re-emitted parses back to the same kind; emit never writes past its length.
pub fn uplink(data: &[u8]) {
    match Uplink::parse(data) {
        Ok(p) => {
            let mut buf = [0xa5u8; MAX_PACKET + 4];
            if let Ok(n) = p.emit(&mut buf) {
                assert!(n <= MAX_PACKET);
                assert!(buf[n..].iter().all(|&b| b == 0xa5));
                let again = Uplink::parse(&buf[..n]).expect("re-emitted uplink parses");
                assert_eq!(again.kind(), p.kind());
                let mut small = [0xa5u8; MAX_PACKET];
                assert!(p.emit(&mut small[..n - 1]).is_err());
            }
        }
        Err(e) => {
            assert!(e.offset() <= data.len().max(1) + 1, "{e}");
            let _ = e.to_string();
        }
    }
}

/// Downlink parsing: never panics, and every parsed answer re-emits to bytes that parse
/// back to the same value.
pub fn downlink(data: &[u8]) {
    match Downlink::parse(data) {
        Ok(p) => {
            let bytes = p.to_bytes().expect("parsed downlink re-emits");
            assert_eq!(Downlink::parse(&bytes).expect("re-parse"), p);
        }
        Err(e) => {
            assert!(e.offset() <= data.len().max(1) + 1, "{e}");
            let _ = e.to_string();
        }
    }
}

/// Log data decoded against an arbitrary layout: byte 0 = layout length (mod 10), then
/// that many type codes, then the data packet's payload.
pub fn log_data(data: &[u8]) {
    let Some((&n, rest)) = data.split_first() else {
        return;
    };
    let n = usize::from(n % 10).min(rest.len());
    let (codes, payload) = rest.split_at(n);
    let layout: Vec<LogType> = codes.iter().map(|&c| LogType::from_code(c)).collect();
    let mut packet = vec![0x5E];
    packet.extend_from_slice(payload);
    if let Ok(Downlink::LogData(d)) = Downlink::parse(&packet) {
        match d.decode(&layout) {
            Ok(values) => assert_eq!(values.len(), layout.len()),
            Err(e) => assert!(e.offset() <= packet.len() + 1, "{e}"),
        }
    }
    let d = LogData {
        block_id: 0,
        timestamp_ms: 0,
        data: payload.to_vec(),
    };
    let _ = d.decode(&layout);
}

/// Quaternion compression of arbitrary floats: never panics, decompresses to a finite unit
/// quaternion describing the same rotation as the (normalised) input.
pub fn quaternion(data: &[u8]) {
    let Some(raw) = data.get(..16) else {
        if let Some(b) = data.get(..4) {
            let comp = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            assert!(quaternion::decompress(comp).iter().all(|c| c.is_finite()));
        }
        return;
    };
    let mut q = [0f32; 4];
    for (i, c) in q.iter_mut().enumerate() {
        *c = f32::from_le_bytes([raw[4 * i], raw[4 * i + 1], raw[4 * i + 2], raw[4 * i + 3]]);
    }
    let wide = q.map(f64::from);
    for comp in [quaternion::compress(q), quaternion::compress_f64(wide)]
        .into_iter()
        .flatten()
    {
        let d = quaternion::decompress(comp);
        assert!(d.iter().all(|c| c.is_finite()));
        let norm2: f64 = wide.iter().map(|c| c * c).sum();
        // Only meaningful when the input normalises without losing all precision.
        if norm2.is_normal() && norm2 > 1e-30 && norm2 < 1e30 {
            let n = norm2.sqrt();
            let dot: f64 = d.iter().zip(wide).map(|(a, b)| f64::from(*a) * b / n).sum();
            assert!(dot.abs() > 0.9999, "{q:?} -> {comp:#010x} -> {d:?}");
        }
    }
}

//! The `qualisys` crate as an oracle for flockd's QTM checks, shared by the fuzz target
//! `mocap_qualisys_packet` and the test crate (`tests/it/common`, via `#[path]`); kept out
//! of the library so flockd itself does not depend on that crate.
//!
//! Contract: where the crate's decoder is known to be safe (frames whose components are all
//! 6D matrix components, types 5 and 11, which it bounds by their size), a data payload
//! flockd accepts (`qualisys_frame::parse_data`) the crate accepts too, with bit-identical
//! bodies. The crate never sees anything else: its decoder aborts on other shapes, which is
//! the defect flockd's own checks exist for. A disagreement panics (the fuzzer's signal).

use flockd::mocap::qualisys_frame::{self as wire, component_type};

/// Compares flockd's decoding of the data payload `data` with the crate's (see the module
/// contract); returns without a check when flockd rejects `data` or it is not 6D-only.
pub fn crate_agrees(data: &[u8]) {
    let Ok(packet) = wire::parse_data(data) else {
        return;
    };
    let six_d_only = packet.component_types.iter().all(|t| {
        matches!(
            *t,
            component_type::BODIES_6D | component_type::BODIES_6D_RESIDUAL
        )
    });
    if !six_d_only {
        return;
    }
    let theirs = match qualisys::DataFrame::decode(data, qualisys::ByteOrder::Little) {
        Ok(f) => f,
        Err(e) => panic!("flockd accepts a 6D payload the crate rejects: {e}"),
    };
    let theirs = theirs.bodies_6d().or_else(|| theirs.bodies_6d_residual());
    let ours = packet.bodies_6d.as_ref();
    assert_eq!(ours.is_some(), theirs.is_some(), "6D component presence");
    if let (Some(o), Some(t)) = (ours, theirs) {
        assert_eq!(o.bodies.len(), t.bodies.len(), "6D body count");
        for (a, b) in o.bodies.iter().zip(&t.bodies) {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let p = [b.position.x, b.position.y, b.position.z];
            assert_eq!(bits(&a.position), bits(&p), "6D position");
            assert_eq!(bits(&a.rotation), bits(&b.rotation), "6D rotation");
            assert_eq!(a.residual.map(f32::to_bits), b.residual.map(f32::to_bits));
        }
    }
}

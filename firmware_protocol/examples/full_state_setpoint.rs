//! Encodes a full-state setpoint (what the station streams to every drone each control
//! period) and prints its radio bytes, then shows the cflib-compatible quantisation.
//!
//! `cargo run -p firmware_protocol --example full_state_setpoint`

use firmware_protocol::wire::{FullState, FullStateWire, Quantization, Uplink, MAX_PACKET};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

pub fn main() {
    // 1 m up, flying +x at 0.5 m/s, yawed 45° (quaternion [x, y, z, w]).
    let (s, c) = (
        std::f32::consts::FRAC_PI_8.sin(),
        std::f32::consts::FRAC_PI_8.cos(),
    );
    let state = FullState {
        position: [0.2496, -1.5, 1.0],
        velocity: [0.5, 0.0, 0.0],
        acceleration: [0.0, 0.0, 0.0],
        quaternion: [0.0, 0.0, s, c],
        angular_rate: [0.0, 0.0, 0.1],
    };
    let packet = Uplink::FullState(state);

    // Into a caller's buffer (no allocation); nothing is written on error.
    let mut buf = [0u8; MAX_PACKET];
    let n = packet
        .emit(&mut buf)
        .expect("a finite full state always fits");
    println!("{}: {} radio bytes: {}", packet.kind(), n, hex(&buf[..n]));

    // The wire carries mm, mm/s, mm/s², mrad/s and a compressed quaternion.
    let wire = FullStateWire::from_si(&state, Quantization::default()).expect("finite");
    println!("on the wire: position {:?} mm", wire.position_mm);

    // cflib truncates toward zero (249 mm here) instead of rounding (250 mm); this mode
    // matches it byte for byte.
    let cflib = FullStateWire::from_si(&state, Quantization::CflibCompatible).expect("in range");
    println!("cflib-compatible position {:?} mm", cflib.position_mm);

    // The drone (or the simulator) decodes the same bytes back.
    let Uplink::FullState(back) = Uplink::parse(&buf[..n]).expect("own output parses") else {
        unreachable!("a full-state packet parses as one");
    };
    println!("decoded position {:?} m", back.position);
    assert!((back.position[1] - state.position[1]).abs() <= 5e-4);
}

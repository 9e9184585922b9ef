//! Runs every example's `main` (their own asserts check what they print about), so
//! `cargo test` exercises the examples and not only builds them.

#[path = "../../examples/decode_downlink.rs"]
mod decode_downlink;
#[path = "../../examples/full_state_setpoint.rs"]
mod full_state_setpoint;
#[path = "../../examples/packed_poses.rs"]
mod packed_poses;

#[test]
fn full_state_setpoint_example_runs() {
    full_state_setpoint::main();
}

#[test]
fn packed_poses_example_runs() {
    packed_poses::main();
}

#[test]
fn decode_downlink_example_runs() {
    decode_downlink::main();
}

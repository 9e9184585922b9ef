//! Simulated Crazyflie swarm (pure): quadrotor plant, Lee controller, mixer, firmware,
//! world, mocap.
//!
//! Everything here is pure: time enters as `now: Duration` / `dt: f64` arguments, noise
//! comes from seeded `ChaCha8Rng`s, nothing reads a clock, does I/O or spawns a thread.
//!
//! - [`quadrotor`]: rigid body + motor lag, RK4 at a fixed step.
//! - [`lee`]: the firmware's Lee SE(3) controller as written (`controller_lee.c`).
//! - [`mixer`]: the firmware's power distribution, cap and dead-zone
//!   (`power_distribution_quadrotor.c`).
//! - [`setpoint`]: the stabilizer's setpoint/state types.
//! - [`stabilizer`]: controller at 500 Hz on the 1 kHz loop, then the mixer.
//! - [`firmware`]: a simulated Crazyflie decoding CRTP (commander, supervisor, HL
//!   commander, estimator, params, logs, nRF ack/safelink side).
//! - [`world`]: N drones on radio channels in virtual time, seeded (lock-step example
//!   there); shared with `crate::transport::sim::SimRadio` and
//!   `crate::mocap::sim::SimMocapSource`.
//! - [`motion_capture`]: simulated mocap frames with noise, latency, dropouts and outages.

pub mod firmware;
pub mod lee;
pub mod mixer;
pub mod motion_capture;
pub mod quadrotor;
pub mod setpoint;
pub mod stabilizer;
pub mod world;

//! Rigid-body quadrotor plant: 13-state rigid body plus four motors with a first-order lag.
//!
//! Contract (frames and conventions as in the Crazyflie firmware):
//! - World frame z up, gravity −g e3; body frame x forward, y left, z up; thrust along +b3.
//! - State: position p, velocity v, unit quaternion q (body→world, Hamilton), body rates ω
//!   (rad/s), and the four motor forces f1..f4 (N) in firmware motor order M1..M4.
//! - ṗ = v; m v̇ = −m g e3 + R(q)(0, 0, Σf); q̇ = ½ q ⊗ (0, ω); J ω̇ = τ − ω × Jω with the
//!   X-layout torques τx = a(−f1−f2+f3+f4), τy = a(−f1+f2+f3−f4), τz = c(−f1+f2−f3+f4),
//!   a = arm/√2, c = thrust-to-torque ratio.
//! - Motor lag: ḟ = (f_cmd − f)/τ. The commanded forces are held over a step (zero-order
//!   hold), so the lag has the closed form f(s) = f_cmd + (f0 − f_cmd)·e^(−s/τ); the RK4
//!   stages evaluate it exactly, which keeps the lag stable for any `dt` (τ = 0: instant).
//! - Fixed-step RK4 in f64, quaternion renormalised after every step (sign never flipped).
//! - Ground contact at z = 0: a drone whose net vertical force points down while on the
//!   ground stays there (z = 0, no vertical velocity, horizontal velocity damped). While its
//!   lift is below half its weight it rests level (yaw kept, zero body rates); between half
//!   and full weight it may tilt on its legs (a contact model that levelled it always would
//!   make the Lee attitude integral wind up without bound when a controller
//!   asks for a tilt on the floor). A drone with motors off falls and lands.
//! - No aerodynamic drag (the firmware's controller and mixer model none either).
//!
//! Pure: `step(dt)` with explicit time, no I/O.

use crate::model::{Quat, Vec3};
use nalgebra::{Quaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Physical parameters of the plant. Defaults: the firmware's default Crazyflie 2.1 build
/// (crazyflie-firmware `platform_defaults_cf2.h`: 29 g, Förster's inertia, 46 mm arm,
/// THRUST_MAX 0.12 N, thrust-to-torque 0.0069929 m) and a 0.03 s motor lag (published
/// Crazyflie motor time constants range from 0 to about 0.15 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QuadrotorParams {
    /// Mass, kg.
    pub mass: f64,
    /// Diagonal inertia (Ixx, Iyy, Izz), kg m².
    pub inertia: [f64; 3],
    /// Centre-to-motor distance, m.
    pub arm_length: f64,
    /// Yaw torque per newton of rotor thrust, m.
    pub thrust_to_torque: f64,
    /// Maximum force of one motor, N.
    pub thrust_max: f64,
    /// Gravity, m/s².
    pub gravity: f64,
    /// Motor first-order time constant, s (0 = instant).
    pub motor_time_constant: f64,
    /// Fraction of the horizontal velocity kept per ground-contact step.
    pub ground_friction_keep: f64,
}

impl Default for QuadrotorParams {
    fn default() -> Self {
        Self {
            mass: 0.029,
            inertia: [16.571710e-6, 16.655602e-6, 29.261652e-6],
            arm_length: 0.046,
            thrust_to_torque: 0.0069929,
            thrust_max: 0.12,
            gravity: 9.81,
            motor_time_constant: 0.03,
            ground_friction_keep: 0.7,
        }
    }
}

impl QuadrotorParams {
    /// Per-axis arm, a = arm/√2.
    pub fn axis_arm(&self) -> f64 {
        self.arm_length * std::f64::consts::FRAC_1_SQRT_2
    }

    /// Collective thrust and body torques (T, τx, τy, τz) for motor forces M1..M4.
    pub fn wrench(&self, f: &[f64; 4]) -> (f64, Vec3) {
        let a = self.axis_arm();
        let c = self.thrust_to_torque;
        let thrust = f[0] + f[1] + f[2] + f[3];
        let torque = Vec3::new(
            a * (-f[0] - f[1] + f[2] + f[3]),
            a * (-f[0] + f[1] + f[2] - f[3]),
            c * (-f[0] + f[1] - f[2] + f[3]),
        );
        (thrust, torque)
    }
}

/// The full plant state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuadrotorState {
    pub position: Vec3,
    pub velocity: Vec3,
    pub orientation: Quat,
    /// Body rates, rad/s.
    pub angular_velocity: Vec3,
    /// Actual motor forces M1..M4, N.
    pub motor_forces: [f64; 4],
}

impl QuadrotorState {
    /// At rest at `position`, level, motors stopped.
    pub fn at_rest(position: Vec3, yaw: f64) -> Self {
        Self {
            position,
            velocity: Vec3::zeros(),
            orientation: Quat::from_euler_angles(0.0, 0.0, yaw),
            angular_velocity: Vec3::zeros(),
            motor_forces: [0.0; 4],
        }
    }

    /// Hovering at `position` with every motor at `m g / 4`.
    pub fn hovering(position: Vec3, params: &QuadrotorParams) -> Self {
        let per_motor = params.mass * params.gravity / 4.0;
        Self {
            motor_forces: [per_motor; 4],
            ..Self::at_rest(position, 0.0)
        }
    }
}

/// Rigid-body part of the state, integrated by RK4.
#[derive(Debug, Clone, Copy)]
struct Body {
    p: Vec3,
    v: Vec3,
    q: Quaternion<f64>,
    w: Vec3,
}

impl Body {
    fn add_scaled(&self, d: &Body, h: f64) -> Body {
        Body {
            p: self.p + d.p * h,
            v: self.v + d.v * h,
            q: self.q + d.q * h,
            w: self.w + d.w * h,
        }
    }
}

/// A simulated quadrotor: parameters, state and the held motor commands.
#[derive(Debug, Clone)]
pub struct Quadrotor {
    pub params: QuadrotorParams,
    state: QuadrotorState,
    /// Commanded motor forces (zero-order hold), N.
    motor_commands: [f64; 4],
}

impl Quadrotor {
    pub fn new(params: QuadrotorParams, state: QuadrotorState) -> Self {
        Self {
            params,
            state,
            motor_commands: state.motor_forces,
        }
    }

    pub fn state(&self) -> &QuadrotorState {
        &self.state
    }

    /// Replace the state (tests, resets).
    pub fn set_state(&mut self, state: QuadrotorState) {
        self.state = state;
    }

    /// Hold these motor forces (N, M1..M4) until the next call; clamped to [0, thrust_max].
    pub fn set_motor_commands(&mut self, forces: [f64; 4]) {
        let max = self.params.thrust_max;
        self.motor_commands = forces.map(|f| {
            if f.is_finite() {
                f.clamp(0.0, max)
            } else {
                0.0
            }
        });
    }

    pub fn motor_commands(&self) -> [f64; 4] {
        self.motor_commands
    }

    /// Specific force measured by an ideal body-frame accelerometer, m/s² (z ≈ +g in hover).
    pub fn body_specific_force(&self) -> Vec3 {
        let (thrust, _) = self.params.wrench(&self.state.motor_forces);
        if self.on_ground() && thrust < self.params.mass * self.params.gravity {
            // Resting on the floor: the floor pushes up with the remaining weight.
            return self.state.orientation.inverse_transform_vector(&Vec3::new(
                0.0,
                0.0,
                self.params.gravity,
            ));
        }
        Vec3::new(0.0, 0.0, thrust / self.params.mass)
    }

    /// World-frame acceleration for the current motor forces, m/s² (zero while resting on
    /// the floor).
    pub fn world_acceleration(&self) -> Vec3 {
        let prm = &self.params;
        let (thrust, _) = prm.wrench(&self.state.motor_forces);
        let accel =
            self.state
                .orientation
                .transform_vector(&Vec3::new(0.0, 0.0, thrust / prm.mass))
                - Vec3::new(0.0, 0.0, prm.gravity);
        if self.on_ground() && accel.z <= 0.0 {
            Vec3::zeros()
        } else {
            accel
        }
    }

    /// True when the drone touches the floor.
    pub fn on_ground(&self) -> bool {
        self.state.position.z <= 0.0
    }

    fn motor_forces_at(&self, f0: &[f64; 4], s: f64) -> [f64; 4] {
        let tau = self.params.motor_time_constant;
        if tau <= 0.0 {
            return self.motor_commands;
        }
        let decay = (-s / tau).exp();
        let mut f = [0.0; 4];
        for i in 0..4 {
            f[i] = self.motor_commands[i] + (f0[i] - self.motor_commands[i]) * decay;
        }
        f
    }

    fn derivative(&self, b: &Body, forces: &[f64; 4]) -> Body {
        let prm = &self.params;
        let (thrust, torque) = prm.wrench(forces);
        let rot = nalgebra::UnitQuaternion::new_normalize(b.q);
        let accel = rot.transform_vector(&Vector3::new(0.0, 0.0, thrust / prm.mass))
            - Vec3::new(0.0, 0.0, prm.gravity);
        let j = Vec3::new(prm.inertia[0], prm.inertia[1], prm.inertia[2]);
        let jw = j.component_mul(&b.w);
        let w_dot = (torque - b.w.cross(&jw)).component_div(&j);
        let q_dot = b.q * Quaternion::from_imag(b.w) * 0.5;
        Body {
            p: b.v,
            v: accel,
            q: q_dot,
            w: w_dot,
        }
    }

    /// Advance by `dt` seconds (RK4, commands held), then apply ground contact.
    pub fn step(&mut self, dt: f64) {
        if dt <= 0.0 || !dt.is_finite() {
            return;
        }
        let f0 = self.state.motor_forces;
        let y = Body {
            p: self.state.position,
            v: self.state.velocity,
            q: *self.state.orientation.quaternion(),
            w: self.state.angular_velocity,
        };
        let f_half = self.motor_forces_at(&f0, dt / 2.0);
        let f_end = self.motor_forces_at(&f0, dt);
        let k1 = self.derivative(&y, &f0);
        let k2 = self.derivative(&y.add_scaled(&k1, dt / 2.0), &f_half);
        let k3 = self.derivative(&y.add_scaled(&k2, dt / 2.0), &f_half);
        let k4 = self.derivative(&y.add_scaled(&k3, dt), &f_end);
        let next = Body {
            p: y.p + (k1.p + k2.p * 2.0 + k3.p * 2.0 + k4.p) * (dt / 6.0),
            v: y.v + (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * (dt / 6.0),
            q: y.q + (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (dt / 6.0),
            w: y.w + (k1.w + k2.w * 2.0 + k3.w * 2.0 + k4.w) * (dt / 6.0),
        };
        let orientation = if next.q.norm() > 1e-12 && next.q.coords.iter().all(|c| c.is_finite()) {
            nalgebra::UnitQuaternion::new_normalize(next.q)
        } else {
            self.state.orientation
        };
        self.state = QuadrotorState {
            position: next.p,
            velocity: next.v,
            orientation,
            angular_velocity: next.w,
            motor_forces: f_end,
        };
        self.apply_ground_contact();
    }

    fn apply_ground_contact(&mut self) {
        if self.state.position.z > 0.0 {
            return;
        }
        let prm = self.params;
        let (thrust, _) = prm.wrench(&self.state.motor_forces);
        let lift = self
            .state
            .orientation
            .transform_vector(&Vec3::new(0.0, 0.0, thrust))
            .z;
        self.state.position.z = 0.0;
        if self.state.velocity.z < 0.0 {
            self.state.velocity.z = 0.0;
        }
        let weight = prm.mass * prm.gravity;
        if lift <= weight {
            // On the floor and not lifting: no vertical motion, sliding damped.
            self.state.velocity.x *= prm.ground_friction_keep;
            self.state.velocity.y *= prm.ground_friction_keep;
            self.state.velocity.z = 0.0;
            if lift < 0.5 * weight {
                // Resting on the legs: level, yaw kept, not rotating. (With the motors
                // spinning up the airframe may tilt on its legs, so that a controller
                // asking for a tilt on the ground does not wind up its integrators.)
                let (_, _, yaw) = self.state.orientation.euler_angles();
                self.state.orientation = Quat::from_euler_angles(0.0, 0.0, yaw);
                self.state.angular_velocity = Vec3::zeros();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_fall_is_exact_quadratic() {
        let mut quad = Quadrotor::new(
            QuadrotorParams::default(),
            QuadrotorState::at_rest(Vec3::new(0.0, 0.0, 10.0), 0.0),
        );
        for _ in 0..1000 {
            quad.step(0.001);
        }
        let z = quad.state().position.z;
        assert!((z - (10.0 - 0.5 * 9.81)).abs() < 1e-9, "z = {z}");
        assert!((quad.state().velocity.z + 9.81).abs() < 1e-9);
    }

    #[test]
    fn motor_off_drone_falls_and_lands() {
        let mut quad = Quadrotor::new(
            QuadrotorParams::default(),
            QuadrotorState::at_rest(Vec3::new(0.0, 0.0, 1.0), 0.3),
        );
        for _ in 0..2000 {
            quad.step(0.001);
        }
        let s = quad.state();
        assert_eq!(s.position.z, 0.0);
        assert_eq!(s.velocity.z, 0.0);
        assert!((s.orientation.euler_angles().2 - 0.3).abs() < 1e-9);
    }

    #[test]
    fn torque_free_body_conserves_energy_and_momentum() {
        let params = QuadrotorParams {
            gravity: 0.0,
            ..Default::default()
        };
        let mut state = QuadrotorState::at_rest(Vec3::new(0.0, 0.0, 5.0), 0.0);
        state.angular_velocity = Vec3::new(3.0, 0.1, 5.0);
        let mut quad = Quadrotor::new(params, state);
        let j = Vec3::from(params.inertia);
        let energy = |s: &QuadrotorState| {
            0.5 * s
                .angular_velocity
                .dot(&j.component_mul(&s.angular_velocity))
        };
        let momentum = |s: &QuadrotorState| {
            s.orientation
                .transform_vector(&j.component_mul(&s.angular_velocity))
        };
        let (e0, l0) = (energy(quad.state()), momentum(quad.state()));
        for _ in 0..10_000 {
            quad.step(0.001);
            assert!((quad.state().orientation.quaternion().norm() - 1.0).abs() < 1e-12);
        }
        let (e1, l1) = (energy(quad.state()), momentum(quad.state()));
        assert!(
            ((e1 - e0) / e0).abs() < 1e-6,
            "energy drift {}",
            (e1 - e0) / e0
        );
        assert!((l1 - l0).norm() / l0.norm() < 1e-6);
    }

    #[test]
    fn constant_yaw_rate_gives_yaw_proportional_to_time() {
        let params = QuadrotorParams {
            gravity: 0.0,
            ..Default::default()
        };
        let mut state = QuadrotorState::at_rest(Vec3::new(0.0, 0.0, 5.0), 0.0);
        state.angular_velocity = Vec3::new(0.0, 0.0, 0.5);
        let mut quad = Quadrotor::new(params, state);
        for _ in 0..1000 {
            quad.step(0.001);
        }
        assert!((quad.state().orientation.euler_angles().2 - 0.5).abs() < 1e-9);
    }

    #[test]
    fn motor_lag_reaches_63_percent_after_one_time_constant() {
        let params = QuadrotorParams::default();
        let mut quad = Quadrotor::new(
            params,
            QuadrotorState::at_rest(Vec3::new(0.0, 0.0, 0.0), 0.0),
        );
        quad.set_motor_commands([0.1; 4]);
        for _ in 0..30 {
            quad.step(0.001);
        }
        let f = quad.state().motor_forces[0];
        assert!((f - 0.1 * (1.0 - (-1.0f64).exp())).abs() < 1e-9, "f = {f}");
    }
}

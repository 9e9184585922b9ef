//! The firmware's Lee SE(3) geometric controller (crazyflie-firmware `controller_lee.c`,
//! after Lee, Leok and McClamroch, CDC 2010), reimplemented step by step as the firmware
//! computes it, in f64.
//!
//! Contract and quirks kept on purpose (they are what a real Crazyflie does):
//! - It runs at 500 Hz (the stabilizer calls it on even 1 kHz ticks) and integrates with a
//!   fixed dt of 1/500 s regardless of the caller.
//! - Desired yaw: yaw-rate mode → current yaw + rate·dt; yaw abs → setpoint yaw; else quat
//!   abs (full-state) → yaw of the setpoint quaternion (its roll/pitch are ignored).
//! - Position branch as soon as *any* of x, y, z is abs: all three positions are used.
//!   Errors are "desired minus actual", clamped to ±100.
//!   F_d = a_d + g e3 + K_v∘e_v + K_p∘e_p + K_i∘i_p; T = m F_d·R e3 (may be negative, the
//!   mixer clamps); T < 0.01 N resets both integrators.
//! - Attitude-only branch otherwise: z disabled and thrust < 1000 → zero output and reset;
//!   else T = thrust/65535·4·THRUST_MAX and R_d from roll, −pitch, ψ_d.
//! - ω reference from jerk only (zero for streamed full-state) plus yaw rate·(z_d·e3); the
//!   roll/pitch rates of the setpoint are ignored.
//! - Attitude integral unbounded (no anti-windup); position integral limit declared but
//!   never applied (we do not apply it either).
//! - M = −K_R∘e_R − K_ω∘e_ω − K_I∘i_R + ω×Jω; the paper's −J(…) term is omitted.
//!
//! Replayed against outputs of the firmware's own C code (Lee + power distribution, eight
//! random states and full-state setpoints, three calls each; `tests/it/sim_firmware_golden.rs`):
//! thrust agrees to 2.0e-7 and torques to 9.9e-7 relative, what float32 against f64 leaves,
//! and the uncapped motor values are identical.

use serde::{Deserialize, Serialize};

use crate::model::Vec3;
use crate::sim::setpoint::{AxisMode, EstimatedState, Setpoint};
use nalgebra::{Matrix3, Rotation3};

/// Controller rate in the firmware, Hz, and its fixed internal dt.
pub const LEE_RATE_HZ: f64 = 500.0;
const LEE_DT: f64 = 1.0 / LEE_RATE_HZ;

/// Lee gains and the model the controller assumes (firmware defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeeParams {
    /// Mass the controller assumes, kg.
    pub mass: f64,
    /// Inertia the controller assumes, kg m².
    pub inertia: [f64; 3],
    pub gravity: f64,
    /// THRUST_MAX per motor (attitude-mode thrust scaling), N.
    pub thrust_max: f64,
    pub kpos_p: [f64; 3],
    pub kpos_d: [f64; 3],
    pub kpos_i: [f64; 3],
    pub kr: [f64; 3],
    pub kw: [f64; 3],
    pub ki_m: [f64; 3],
}

impl Default for LeeParams {
    fn default() -> Self {
        Self {
            mass: 0.029,
            inertia: [16.571710e-6, 16.655602e-6, 29.261652e-6],
            gravity: 9.81,
            thrust_max: 0.12,
            kpos_p: [7.0, 7.0, 7.0],
            kpos_d: [4.0, 4.0, 4.0],
            kpos_i: [0.0, 0.0, 0.0],
            kr: [0.007, 0.007, 0.008],
            kw: [0.00115, 0.00115, 0.002],
            ki_m: [0.03, 0.03, 0.03],
        }
    }
}

/// Controller output in force/torque mode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Collective thrust, N (may be negative).
    pub thrust: f64,
    /// Body torque, N·m.
    pub torque: Vec3,
}

/// The Lee controller with its two integrators.
#[derive(Debug, Clone)]
pub struct LeeController {
    pub params: LeeParams,
    integral_position: Vec3,
    integral_attitude: Vec3,
}

fn yaw_of(q: &crate::model::Quat) -> f64 {
    let (x, y, z, w) = (q.i, q.j, q.k, q.w);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn vee(m: &Matrix3<f64>) -> Vec3 {
    Vec3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

fn clamp_vec(v: Vec3, limit: f64) -> Vec3 {
    v.map(|c| c.clamp(-limit, limit))
}

impl LeeController {
    pub fn new(params: LeeParams) -> Self {
        Self {
            params,
            integral_position: Vec3::zeros(),
            integral_attitude: Vec3::zeros(),
        }
    }

    /// Reset both integrators (firmware `controllerLeeReset`).
    pub fn reset(&mut self) {
        self.integral_position = Vec3::zeros();
        self.integral_attitude = Vec3::zeros();
    }

    /// The attitude integrator (for tests and logs).
    pub fn attitude_integral(&self) -> Vec3 {
        self.integral_attitude
    }

    /// One controller call (the caller runs it at 500 Hz).
    pub fn update(&mut self, setpoint: &Setpoint, state: &EstimatedState) -> ControlOutput {
        let prm = self.params;
        let mode = &setpoint.mode;
        let rot = state.orientation.to_rotation_matrix();
        let r = *rot.matrix();
        let e3 = Vec3::z();

        let desired_yaw = if mode.yaw == AxisMode::Velocity {
            state.yaw() + setpoint.attitude_rate.z.to_radians() * LEE_DT
        } else if mode.yaw == AxisMode::Abs {
            setpoint.attitude.z.to_radians()
        } else if mode.quat == AxisMode::Abs {
            yaw_of(&setpoint.attitude_quaternion)
        } else {
            0.0
        };

        let thrust;
        let (x_axis, y_axis, z_axis);
        if mode.x == AxisMode::Abs || mode.y == AxisMode::Abs || mode.z == AxisMode::Abs {
            let acc_d = setpoint.acceleration + e3 * prm.gravity;
            let pos_error = clamp_vec(setpoint.position - state.position, 100.0);
            let vel_error = clamp_vec(setpoint.velocity - state.velocity, 100.0);
            self.integral_position += pos_error * LEE_DT;
            let f_d = acc_d
                + Vec3::from(prm.kpos_d).component_mul(&vel_error)
                + Vec3::from(prm.kpos_p).component_mul(&pos_error)
                + Vec3::from(prm.kpos_i).component_mul(&self.integral_position);
            thrust = prm.mass * f_d.dot(&(r * e3));
            if thrust < 0.01 {
                self.reset();
            }
            z_axis = if thrust > 0.0 && f_d.norm() > 0.0 {
                f_d.normalize()
            } else {
                e3
            };
            let heading = Vec3::new(desired_yaw.cos(), desired_yaw.sin(), 0.0);
            let cross = z_axis.cross(&heading);
            y_axis = if cross.norm() > 0.0 {
                cross.normalize()
            } else {
                Vec3::y()
            };
            x_axis = y_axis.cross(&z_axis);
        } else {
            if mode.z == AxisMode::Disable && setpoint.thrust < 1000.0 {
                self.reset();
                return ControlOutput::default();
            }
            thrust = setpoint.thrust / 65535.0 * 4.0 * prm.thrust_max;
            let rd = Rotation3::from_euler_angles(
                setpoint.attitude.x.to_radians(),
                -setpoint.attitude.y.to_radians(),
                desired_yaw,
            );
            let m = rd.matrix();
            x_axis = m.column(0).into_owned();
            y_axis = m.column(1).into_owned();
            z_axis = m.column(2).into_owned();
        }
        let rd = Matrix3::from_columns(&[x_axis, y_axis, z_axis]);

        let e_r = vee(&(rd.transpose() * r - r.transpose() * rd)) * 0.5;

        let omega = state.gyro_deg_s.map(f64::to_radians);
        let h_omega = if thrust.abs() > 0.0 {
            (setpoint.jerk - z_axis * z_axis.dot(&setpoint.jerk)) * (prm.mass / thrust)
        } else {
            Vec3::zeros()
        };
        let omega_des = Vec3::new(
            -h_omega.dot(&y_axis),
            h_omega.dot(&x_axis),
            setpoint.attitude_rate.z.to_radians() * z_axis.dot(&e3),
        );
        let omega_ref = r.transpose() * rd * omega_des;
        let e_omega = omega - omega_ref;

        self.integral_attitude += e_r * LEE_DT;

        let j = Vec3::from(prm.inertia);
        let torque = -Vec3::from(prm.kr).component_mul(&e_r)
            - Vec3::from(prm.kw).component_mul(&e_omega)
            - Vec3::from(prm.ki_m).component_mul(&self.integral_attitude)
            + omega.cross(&j.component_mul(&omega));
        ControlOutput { thrust, torque }
    }
}

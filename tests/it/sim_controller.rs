//! Plant + firmware Lee controller + mixer against reference numbers: nine golden cases
//! (thrust, torques and motor PWM from one call of the firmware's own C `controller_lee.c` and
//! power distribution, CF2 build with 2.1+ propellers), analytic checks (hover at the analytic
//! thrust, the sag of a plant/controller mass mismatch) and step/tracking
//! numbers of a reference simulation with the firmware Lee gains, all in virtual time (no
//! wall clock).

use flockd::model::{Quat, Vec3};
use flockd::sim::lee::{LeeController, LeeParams};
use flockd::sim::mixer::{mix, MixerParams};
use flockd::sim::quadrotor::{Quadrotor, QuadrotorParams, QuadrotorState};
use flockd::sim::setpoint::{EstimatedState, Setpoint};
use flockd::sim::stabilizer::Stabilizer;

fn hover_state() -> EstimatedState {
    EstimatedState {
        position: Vec3::new(0.0, 0.0, 1.0),
        velocity: Vec3::zeros(),
        orientation: Quat::identity(),
        gyro_deg_s: Vec3::zeros(),
    }
}

fn hover_setpoint(yaw_deg: f64) -> Setpoint {
    Setpoint::full_state(
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::zeros(),
        Vec3::zeros(),
        Quat::from_euler_angles(0.0, 0.0, yaw_deg.to_radians()),
        Vec3::zeros(),
    )
}

struct Golden {
    name: &'static str,
    thrust: f64,
    torque: [f64; 3],
    uncapped: [i64; 4],
    capped: [u16; 4],
}

fn check_golden(setpoint: Setpoint, state: EstimatedState, want: Golden) {
    let mut lee = LeeController::new(LeeParams::default());
    let out = lee.update(&setpoint, &state);
    let name = want.name;
    assert!(
        (out.thrust - want.thrust).abs() < 1e-6,
        "{name}: T = {}",
        out.thrust
    );
    for axis in 0..3 {
        // The table prints torques to 5 significant digits, so half of its last digit is
        // added to the spec's 1e-8 N·m tolerance.
        let printed = want.torque[axis].abs();
        let resolution = if printed > 0.0 {
            0.5 * 10f64.powf(printed.log10().floor() - 4.0)
        } else {
            0.0
        };
        assert!(
            (out.torque[axis] - want.torque[axis]).abs() < 1e-8 + resolution,
            "{name}: torque[{axis}] = {:e}, want {:e}",
            out.torque[axis],
            want.torque[axis]
        );
    }
    let mixed = mix(&MixerParams::default(), out.thrust, &out.torque);
    for m in 0..4 {
        assert!(
            (mixed.uncapped[m] - want.uncapped[m]).abs() <= 1,
            "{name}: uncapped M{} = {}, want {}",
            m + 1,
            mixed.uncapped[m],
            want.uncapped[m]
        );
        assert!(
            (i64::from(mixed.capped[m]) - i64::from(want.capped[m])).abs() <= 1,
            "{name}: capped M{} = {}, want {}",
            m + 1,
            mixed.capped[m],
            want.capped[m]
        );
    }
}

#[test]
fn golden_g1_hover() {
    check_golden(
        hover_setpoint(0.0),
        hover_state(),
        Golden {
            name: "G1",
            thrust: 0.284490,
            torque: [0.0, 0.0, 0.0],
            uncapped: [38841; 4],
            capped: [38841; 4],
        },
    );
}

#[test]
fn golden_g2_x_offset() {
    let mut sp = hover_setpoint(0.0);
    sp.position.x = 0.1;
    check_golden(
        sp,
        hover_state(),
        Golden {
            name: "G2",
            thrust: 0.284490,
            torque: [0.0, 5.0249e-4, 0.0],
            uncapped: [36732, 40950, 40950, 36732],
            capped: [36732, 40950, 40950, 36732],
        },
    );
}

#[test]
fn golden_g3_z_offset() {
    let mut sp = hover_setpoint(0.0);
    sp.position.z = 1.1;
    check_golden(
        sp,
        hover_state(),
        Golden {
            name: "G3",
            thrust: 0.304790,
            torque: [0.0, 0.0, 0.0],
            uncapped: [41613; 4],
            capped: [41613; 4],
        },
    );
}

#[test]
fn golden_g4_roll_rate() {
    let mut state = hover_state();
    state.gyro_deg_s = Vec3::new(1.0f64.to_degrees(), 0.0, 0.0);
    check_golden(
        hover_setpoint(0.0),
        state,
        Golden {
            name: "G4",
            thrust: 0.284490,
            torque: [-1.1500e-3, 0.0, 0.0],
            uncapped: [43668, 43668, 34014, 34014],
            capped: [43668, 43668, 34014, 34014],
        },
    );
}

#[test]
fn golden_g5_rolled_10_deg() {
    let mut state = hover_state();
    state.orientation = Quat::from_euler_angles(10f64.to_radians(), 0.0, 0.0);
    check_golden(
        hover_setpoint(0.0),
        state,
        Golden {
            name: "G5",
            thrust: 0.280168,
            torque: [-1.2260e-3, 0.0, 0.0],
            uncapped: [43397, 43397, 33105, 33105],
            capped: [43397, 43397, 33105, 33105],
        },
    );
}

#[test]
fn golden_g6_yaw_10_deg() {
    check_golden(
        hover_setpoint(10.0),
        hover_state(),
        Golden {
            name: "G6",
            thrust: 0.284490,
            torque: [0.0, 0.0, 1.3996e-3],
            uncapped: [11515, 66168, 11515, 66168],
            capped: [10882, 65535, 10882, 65535],
        },
    );
}

#[test]
fn golden_g7_feedforward_acceleration() {
    let mut sp = hover_setpoint(0.0);
    sp.velocity = Vec3::new(0.5, 0.0, 0.0);
    sp.acceleration = Vec3::new(1.0, 0.0, 0.0);
    let mut state = hover_state();
    state.velocity = Vec3::new(0.5, 0.0, 0.0);
    check_golden(
        sp,
        state,
        Golden {
            name: "G7",
            thrust: 0.284490,
            torque: [0.0, 7.1596e-4, 0.0],
            uncapped: [35836, 41847, 41847, 35836],
            capped: [35836, 41847, 41847, 35836],
        },
    );
}

#[test]
fn golden_g8_yaw_rate_90_deg_s() {
    let mut sp = hover_setpoint(0.0);
    sp.attitude_rate.z = 90.0;
    check_golden(
        sp,
        hover_state(),
        Golden {
            name: "G8",
            thrust: 0.284490,
            torque: [0.0, 0.0, 3.1416e-3],
            uncapped: [0, 100179, 0, 100179],
            capped: [0, 65535, 0, 65535],
        },
    );
}

#[test]
fn golden_g9_yaw_60_deg() {
    check_golden(
        hover_setpoint(60.0),
        hover_state(),
        Golden {
            name: "G9",
            thrust: 0.284490,
            torque: [0.0, 0.0, 6.9802e-3],
            uncapped: [0, 175124, 0, 175124],
            capped: [0, 65535, 0, 65535],
        },
    );
}

/// Plant + stabilizer in lock-step: physics 1 kHz, controller 500 Hz, true state.
struct Loop {
    quad: Quadrotor,
    stabilizer: Stabilizer,
    tick: u64,
}

impl Loop {
    fn new(plant: QuadrotorParams, lee: LeeParams, start: Vec3) -> Self {
        Self {
            quad: Quadrotor::new(plant, QuadrotorState::hovering(start, &plant)),
            stabilizer: Stabilizer::new(lee, MixerParams::default()),
            tick: 0,
        }
    }

    fn estimate(&self) -> EstimatedState {
        let s = self.quad.state();
        EstimatedState {
            position: s.position,
            velocity: s.velocity,
            orientation: s.orientation,
            gyro_deg_s: s.angular_velocity.map(f64::to_degrees),
        }
    }

    fn step(&mut self, setpoint: &Setpoint) {
        let est = self.estimate();
        let forces = self.stabilizer.tick(self.tick, setpoint, &est);
        self.quad.set_motor_commands(forces);
        self.quad.step(0.001);
        self.tick += 1;
    }
}

struct StepMetrics {
    t50: f64,
    overshoot_pct: f64,
    settle_2pct: f64,
}

fn step_metrics(samples: &[(f64, f64)], step: f64) -> StepMetrics {
    let t50 = samples
        .iter()
        .find(|(_, y)| *y >= 0.5 * step)
        .map(|s| s.0)
        .unwrap_or(f64::INFINITY);
    let peak = samples.iter().map(|s| s.1).fold(f64::MIN, f64::max);
    let settle = samples
        .iter()
        .rev()
        .find(|(_, y)| (y - step).abs() > 0.02 * step)
        .map(|s| s.0)
        .unwrap_or(0.0);
    StepMetrics {
        t50,
        overshoot_pct: (peak - step) / step * 100.0,
        settle_2pct: settle,
    }
}

fn within_10pct(got: f64, want: f64) -> bool {
    (got - want).abs() <= 0.1 * want
}

#[test]
fn hover_from_analytic_thrust_does_not_drift() {
    let plant = QuadrotorParams::default();
    let mut lp = Loop::new(plant, LeeParams::default(), Vec3::new(0.0, 0.0, 1.0));
    let sp = hover_setpoint(0.0);
    for _ in 0..5000 {
        lp.step(&sp);
    }
    let drift = (lp.quad.state().position - Vec3::new(0.0, 0.0, 1.0)).norm();
    assert!(drift < 1e-5, "drift {drift}");
    // PWM truncation: the loop settles within one count of the analytic 38841.
    for pwm in lp.stabilizer.mixer_output().capped {
        assert!((i32::from(pwm) - 38841).abs() <= 1, "pwm {pwm}");
    }
}

#[test]
fn mass_mismatch_sags_by_analytic_amount() {
    let plant = QuadrotorParams {
        mass: 0.034,
        ..Default::default()
    };
    let mut lp = Loop::new(plant, LeeParams::default(), Vec3::new(0.0, 0.0, 1.0));
    let sp = hover_setpoint(0.0);
    for _ in 0..15000 {
        lp.step(&sp);
    }
    let sag = 1.0 - lp.quad.state().position.z;
    let analytic = 0.005 * 9.81 / (0.029 * 7.0);
    assert!(
        (sag - analytic).abs() < 0.01 * analytic,
        "sag {sag}, analytic {analytic}"
    );
}

fn run_step(axis: usize, step: f64, tau: f64) -> StepMetrics {
    let plant = QuadrotorParams {
        motor_time_constant: tau,
        ..Default::default()
    };
    let mut lp = Loop::new(plant, LeeParams::default(), Vec3::new(0.0, 0.0, 1.0));
    let mut sp = hover_setpoint(0.0);
    sp.position[axis] += step;
    let mut samples = Vec::new();
    for tick in 0..5000u64 {
        lp.step(&sp);
        let y = lp.quad.state().position[axis] - if axis == 2 { 1.0 } else { 0.0 };
        samples.push(((tick + 1) as f64 * 0.001, y));
    }
    step_metrics(&samples, step)
}

#[test]
fn x_step_1m_matches_reference() {
    // Reference step response (firmware Lee gains): τ 0.03 → t50 0.543 s, OS 3.7 %, ts2 2.09 s.
    for (tau, t50, os, ts2) in [
        (0.0, 0.546, 4.0, 2.11),
        (0.03, 0.543, 3.7, 2.09),
        (0.072, 0.542, 3.3, 2.06),
    ] {
        let m = run_step(0, 1.0, tau);
        assert!(within_10pct(m.t50, t50), "τ {tau}: t50 {}", m.t50);
        assert!(
            (m.overshoot_pct - os).abs() <= 1.0,
            "τ {tau}: OS {}",
            m.overshoot_pct
        );
        assert!(
            within_10pct(m.settle_2pct, ts2),
            "τ {tau}: ts2 {}",
            m.settle_2pct
        );
    }
}

#[test]
fn z_step_half_metre_matches_reference() {
    for (tau, t50, os, ts2) in [
        (0.0, 0.555, 2.6, 2.14),
        (0.03, 0.555, 2.5, 2.01),
        (0.072, 0.561, 2.3, 1.78),
    ] {
        let m = run_step(2, 0.5, tau);
        assert!(within_10pct(m.t50, t50), "τ {tau}: t50 {}", m.t50);
        assert!(
            (m.overshoot_pct - os).abs() <= 1.0,
            "τ {tau}: OS {}",
            m.overshoot_pct
        );
        assert!(
            within_10pct(m.settle_2pct, ts2),
            "τ {tau}: ts2 {}",
            m.settle_2pct
        );
    }
}

#[test]
fn yaw_step_10_deg_overshoots_like_firmware() {
    let plant = QuadrotorParams {
        motor_time_constant: 0.0,
        ..Default::default()
    };
    let mut lp = Loop::new(plant, LeeParams::default(), Vec3::new(0.0, 0.0, 1.0));
    let sp = hover_setpoint(10.0);
    let mut samples = Vec::new();
    for tick in 0..4000u64 {
        lp.step(&sp);
        let yaw = lp.quad.state().orientation.euler_angles().2.to_degrees();
        samples.push(((tick + 1) as f64 * 0.001, yaw));
    }
    let m = step_metrics(&samples, 10.0);
    assert!(
        (m.overshoot_pct - 31.5).abs() <= 1.0,
        "OS {}",
        m.overshoot_pct
    );
    assert!(within_10pct(m.t50, 0.139), "t50 {}", m.t50);
    assert!(lp.stabilizer.cap_events() >= 1);
}

/// RMS tracking error of the 1 m / 1 rad/s circle, setpoint updated every `hold_ticks`.
fn circle_rms(hold_ticks: u64, tau: f64) -> f64 {
    let plant = QuadrotorParams {
        motor_time_constant: tau,
        ..Default::default()
    };
    let mut lp = Loop::new(plant, LeeParams::default(), Vec3::new(1.0, 0.0, 1.0));
    let circle = |t: f64| {
        Setpoint::full_state(
            Vec3::new(t.cos(), t.sin(), 1.0),
            Vec3::new(-t.sin(), t.cos(), 0.0),
            Vec3::new(-t.cos(), -t.sin(), 0.0),
            Quat::identity(),
            Vec3::zeros(),
        )
    };
    let mut sp = circle(0.0);
    let (mut sum_sq, mut n) = (0.0, 0u32);
    for tick in 0..20_000u64 {
        let t = tick as f64 * 0.001;
        if tick % hold_ticks == 0 {
            sp = circle(t);
        }
        lp.step(&sp);
        let t_after = t + 0.001;
        if t_after >= 10.0 {
            let want = Vec3::new(t_after.cos(), t_after.sin(), 1.0);
            sum_sq += (lp.quad.state().position - want).norm_squared();
            n += 1;
        }
    }
    (sum_sq / f64::from(n)).sqrt()
}

#[test]
fn circle_tracking_full_state_feedforward() {
    // Reference circle tracking: 5.2 mm RMS at every controller tick for every τ; 6.4 mm streamed at 50 Hz.
    for tau in [0.0, 0.03] {
        let rms = circle_rms(2, tau);
        assert!(
            (rms - 0.0052).abs() <= 0.2 * 0.0052 + 0.001,
            "τ {tau}: RMS {rms}"
        );
    }
    let rms50 = circle_rms(20, 0.03);
    assert!(
        (rms50 - 0.0064).abs() <= 0.2 * 0.0064 + 0.001,
        "50 Hz: RMS {rms50}"
    );
}

#[test]
fn closed_loop_is_deterministic() {
    let run = || {
        let mut lp = Loop::new(
            QuadrotorParams::default(),
            LeeParams::default(),
            Vec3::new(0.0, 0.0, 1.0),
        );
        let mut sp = hover_setpoint(20.0);
        sp.position = Vec3::new(0.3, -0.2, 1.4);
        for _ in 0..1500 {
            lp.step(&sp);
        }
        *lp.quad.state()
    };
    assert_eq!(run(), run());
}

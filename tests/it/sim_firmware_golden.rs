//! The simulated stabilizer (Lee controller + power distribution) and high-level takeoff
//! against outputs of the real Crazyflie firmware (`tests/fixtures/firmware/`, see its
//! README for the firmware commit and how the vectors were made).

use std::path::PathBuf;

use flockd::model::{Quat, Vec3};
use flockd::sim::firmware::high_level::{HighLevelCommand, HighLevelCommander, ERR_OK};
use flockd::sim::lee::LeeParams;
use flockd::sim::mixer::MixerParams;
use flockd::sim::setpoint::{AxisMode, EstimatedState, Setpoint};
use flockd::sim::stabilizer::Stabilizer;
use nalgebra::Quaternion;
use serde::Deserialize;

#[derive(Deserialize)]
struct Golden {
    lee_cases: Vec<LeeCase>,
    takeoff: Takeoff,
}

#[derive(Deserialize)]
struct LeeCase {
    pos: [f64; 3],
    vel: [f64; 3],
    quat_xyzw: [f64; 4],
    gyro_dps: [f64; 3],
    sp_pos: [f64; 3],
    sp_vel: [f64; 3],
    sp_acc: [f64; 3],
    sp_jerk: [f64; 3],
    sp_yaw_deg: f64,
    sp_yawrate_dps: f64,
    out: Vec<LeeOutput>,
}

#[derive(Deserialize)]
struct LeeOutput {
    #[serde(rename = "thrustSi")]
    thrust_si: f64,
    torque: [f64; 3],
    motors_uncapped: [i64; 4],
}

#[derive(Deserialize)]
struct Takeoff {
    samples: Vec<TakeoffSample>,
}

#[derive(Deserialize)]
struct TakeoffSample {
    t: f64,
    pos: [f64; 3],
    vel: [f64; 3],
    acc: [f64; 3],
    jerk: [f64; 3],
    yaw: f64,
}

fn golden() -> Golden {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/firmware/firmware_golden.json");
    let text = std::fs::read_to_string(&path).expect("golden vectors are in the repository");
    serde_json::from_str(&text).expect("golden vectors parse")
}

/// What the firmware reads: every input is a float32.
fn f32v(v: [f64; 3]) -> Vec3 {
    Vec3::from(v.map(|c| f64::from(c as f32)))
}

fn f32s(c: f64) -> f64 {
    f64::from(c as f32)
}

fn state_of(case: &LeeCase) -> EstimatedState {
    let [x, y, z, w] = case.quat_xyzw.map(f32s);
    EstimatedState {
        position: f32v(case.pos),
        velocity: f32v(case.vel),
        orientation: Quat::from_quaternion(Quaternion::new(w, x, y, z)),
        gyro_deg_s: f32v(case.gyro_dps),
    }
}

fn setpoint_of(case: &LeeCase) -> Setpoint {
    let mut sp = Setpoint {
        position: f32v(case.sp_pos),
        velocity: f32v(case.sp_vel),
        acceleration: f32v(case.sp_acc),
        jerk: f32v(case.sp_jerk),
        ..Setpoint::default()
    };
    sp.attitude.z = f32s(case.sp_yaw_deg);
    sp.attitude_rate.z = f32s(case.sp_yawrate_dps);
    sp.mode.x = AxisMode::Abs;
    sp.mode.y = AxisMode::Abs;
    sp.mode.z = AxisMode::Abs;
    sp.mode.yaw = AxisMode::Abs;
    sp
}

fn rel(got: f64, want: f64) -> f64 {
    if want == 0.0 {
        got.abs()
    } else {
        ((got - want) / want).abs()
    }
}

/// Thrust and torque tolerances, relative. The firmware computes in float32 (ε = 6e-8) on
/// float32 inputs, flockd in f64 on the same inputs: thrust (one dot product) agrees to
/// 2.0e-7 on these cases; a torque sums −K_R·e_R, −K_ω·e_ω, −K_I·∫e_R and ω×Jω, terms
/// that partly cancel, so its float32 rounding shows up to 9.9e-7 of the result.
const THRUST_RELATIVE: f64 = 5e-7;
const TORQUE_RELATIVE: f64 = 2e-6;

#[test]
fn lee_controller_and_power_distribution_match_the_firmware() {
    let golden = golden();
    assert_eq!(golden.lee_cases.len(), 8);
    for (n, case) in golden.lee_cases.iter().enumerate() {
        let mut stabilizer = Stabilizer::new(LeeParams::default(), MixerParams::default());
        let (setpoint, state) = (setpoint_of(case), state_of(case));
        let mut held = None;
        for tick in 0..5u64 {
            stabilizer.tick(tick, &setpoint, &state);
            let out = stabilizer.control_output();
            if tick % 2 == 1 {
                // Odd ticks hold the last controller output (the integrator does not move).
                assert_eq!(Some(out), held, "case {n} tick {tick}");
                continue;
            }
            held = Some(out);
            let want = &case.out[(tick / 2) as usize];
            let at = format!("case {n} tick {tick}");
            let e = rel(out.thrust, want.thrust_si);
            assert!(
                e <= THRUST_RELATIVE,
                "{at}: thrust {} vs {} ({e:e})",
                out.thrust,
                want.thrust_si
            );
            for axis in 0..3 {
                let e = rel(out.torque[axis], want.torque[axis]);
                assert!(
                    e <= TORQUE_RELATIVE,
                    "{at}: torque[{axis}] {:e} vs {:e} ({e:e})",
                    out.torque[axis],
                    want.torque[axis]
                );
            }
            // PWM values truncate the same way as the firmware's on every case.
            assert_eq!(
                stabilizer.mixer_output().uncapped,
                want.motors_uncapped,
                "{at}: motors before the cap"
            );
        }
    }
}

/// The firmware evaluates the 7th-order takeoff polynomial in float32 with terms up to
/// ~130 (t = 2 s) that cancel to ~1, so its samples carry rounding of up to 1.3e-5 in
/// absolute terms (it ends at z = 0.9999970, not 1.0; yaw at 1.7e-6, not 0). Each
/// quantity is compared to within 1e-5 of its largest magnitude over the takeoff.
const TAKEOFF_RELATIVE_TO_PEAK: f64 = 1e-5;

#[test]
fn high_level_takeoff_matches_the_firmware_planner() {
    let golden = golden();
    let samples = &golden.takeoff.samples;
    assert_eq!(samples.len(), 23);
    let mut hl = HighLevelCommander::new();
    let start = EstimatedState {
        position: Vec3::new(0.2, -0.1, 0.05),
        velocity: Vec3::zeros(),
        orientation: Quat::from_euler_angles(0.0, 0.0, 0.3),
        gyro_deg_s: Vec3::zeros(),
    };
    // Stopped, the commander takes its start from the state estimate.
    assert_eq!(hl.update(0.0, &start), Some(Setpoint::default()));
    let takeoff = HighLevelCommand::Takeoff {
        group_mask: 0,
        height: 1.0,
        yaw: Some(0.0),
        duration_s: 2.0,
    };
    assert_eq!(hl.handle(0.0, takeoff, true), ERR_OK);
    let got: Vec<Setpoint> = samples
        .iter()
        .map(|s| {
            hl.update(s.t, &start)
                .expect("the commander always offers a setpoint")
        })
        .collect();
    type Pick = fn(&Setpoint, &TakeoffSample) -> (Vec3, Vec3);
    let quantities: [(&str, Pick); 5] = [
        ("position", |sp, s| (sp.position, Vec3::from(s.pos))),
        ("velocity", |sp, s| (sp.velocity, Vec3::from(s.vel))),
        ("acceleration", |sp, s| (sp.acceleration, Vec3::from(s.acc))),
        ("jerk", |sp, s| (sp.jerk, Vec3::from(s.jerk))),
        ("yaw", |sp, s| {
            (Vec3::x() * sp.attitude.z.to_radians(), Vec3::x() * s.yaw)
        }),
    ];
    for (name, pick) in quantities {
        let peak = samples
            .iter()
            .zip(&got)
            .map(|(s, sp)| pick(sp, s).1.amax())
            .fold(0.0, f64::max);
        for (s, sp) in samples.iter().zip(&got) {
            let (ours, firmware) = pick(sp, s);
            let error = (ours - firmware).amax();
            assert!(
                error <= TAKEOFF_RELATIVE_TO_PEAK * peak,
                "t {}: {name} {ours:?} vs {firmware:?} ({error:e}, peak {peak})",
                s.t
            );
        }
    }
    let sp = got.last().expect("samples");
    assert!(sp.mode.x == AxisMode::Abs && sp.mode.yaw == AxisMode::Abs);
    assert!(hl.is_finished());
}

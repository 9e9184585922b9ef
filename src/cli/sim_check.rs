//! `flockd sim-check`: fly a few simulated Crazyflies through takeoff, a streamed full-state
//! circle and landing, entirely through encoded CRTP over the loopback transport, and print
//! the tracking error and a pass/fail line. `--bench` instead measures the real-time factor
//! of N drones hovering for a simulated duration on one thread.
//!
//! The flight (all packets built with `firmware_protocol::wire`, sent with
//! `transport::sim::SimRadio`, virtual time in 1 ms world steps, station loop at 100 Hz):
//! 1. configure each drone by unicast param set-by-name (`stabilizer.controller` = 5,
//!    `stabilizer.estimator` = 2), check the answers, reset the estimator after the first
//!    mocap poses; mocap poses go out by broadcast as packed external poses (2 per packet)
//!    every frame, and the drones fly on the "external pose" estimator;
//! 2. HL takeoff by broadcast (repeated 3×) to 1 m in 2 s, hover;
//! 3. stream a full-state circle (radius `--radius`, 1 rad/s, position, velocity and
//!    acceleration feed-forward) by unicast at 50 Hz for `--circle-s` seconds;
//! 4. HL go-to back to the start, notify-setpoints-stop, HL land by broadcast, wait.
//!
//! Pass: every drone's RMS tracking error (true position vs the circle, after a 2 s
//! transient) is below `--max-rms-m`, every param answer was OK, every drone ends on the
//! floor with motors off and no drone locked.

use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use firmware_protocol::wire::{
    Downlink, ExtPosePacked, FullState, GoTo, NotifySetpointStop, PackedPose, ParamSetByName,
    ParamValue, TakeoffLand, Uplink,
};

use super::CliResult;
use crate::config::ranges::{self, count_flag, float_flag};
use crate::mocap::config::SimMocapConfig;
use crate::mocap::sim::SimMocapSource;
use crate::mocap::{MocapFrame, MocapSource};
use crate::model::Vec3;
use crate::sim::firmware::estimator::EstimatorMode;
use crate::sim::firmware::SimFirmwareParams;
use crate::sim::world::{SharedWorld, SimDroneSpec, World};
use crate::transport::sim::{SimRadio, SimRadioConfig};
use crate::transport::{Destination, RadioAddress, SendOutcome, Transport};

#[derive(Debug, Clone, clap::Args)]
pub struct SimCheckArgs {
    /// Number of simulated drones.
    #[arg(long, default_value_t = 3, value_parser = count_flag(&ranges::SIM_CHECK_DRONES))]
    pub drones: usize,
    /// Seed of every noise source.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Circle radius, m.
    #[arg(long, default_value_t = 0.5, value_parser = float_flag(&ranges::SIM_CHECK_RADIUS))]
    pub radius: f64,
    /// Duration of the streamed circle, s.
    #[arg(long = "circle-duration", visible_alias = "circle-s", value_name = "SECONDS", default_value_t = 10.0, value_parser = float_flag(&ranges::SIM_CHECK_CIRCLE_S))]
    pub circle_s: f64,
    /// Pass threshold on each drone's RMS tracking error, m.
    #[arg(long = "max-rms", visible_alias = "max-rms-m", value_name = "METRES", default_value_t = 0.03, value_parser = float_flag(&ranges::SIM_CHECK_MAX_RMS_M))]
    pub max_rms_m: f64,
    /// Measure the real-time factor instead (N drones hovering, see --bench-drones).
    #[arg(long)]
    pub bench: bool,
    /// Drones in the benchmark.
    #[arg(long, default_value_t = 10, value_parser = count_flag(&ranges::SIM_CHECK_BENCH_DRONES))]
    pub bench_drones: usize,
    /// Simulated seconds in the benchmark.
    #[arg(long = "bench-duration", visible_alias = "bench-s", value_name = "SECONDS", default_value_t = 60.0, value_parser = float_flag(&ranges::SIM_CHECK_BENCH_S))]
    pub bench_s: f64,
}

impl Default for SimCheckArgs {
    fn default() -> Self {
        Self {
            drones: 3,
            seed: 1,
            radius: 0.5,
            circle_s: 10.0,
            max_rms_m: 0.03,
            bench: false,
            bench_drones: 10,
            bench_s: 60.0,
        }
    }
}

/// What the flight measured.
#[derive(Debug, Clone, PartialEq)]
pub struct SimCheckReport {
    /// Per drone: (name, RMS error m, max error m).
    pub tracking: Vec<(String, f64, f64)>,
    pub param_answers_ok: usize,
    pub param_answers_expected: usize,
    /// Per drone: landed with motors off.
    pub landed: Vec<bool>,
    /// Per drone: supervisor locked.
    pub locked: Vec<bool>,
    pub packets_sent: u64,
    pub passed: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum SimCheckError {
    #[error("{flag} must be 1..=200, got {count}")]
    BadDroneCount { flag: &'static str, count: usize },
    #[error("--{name} must be a positive finite number, got {value}")]
    BadNumber { name: &'static str, value: f64 },
    #[error("{0}")]
    Setup(String),
    #[error("packet encoding failed: {0}")]
    Encode(String),
    #[error("transport: {0}")]
    Transport(String),
}

fn address(i: usize) -> RadioAddress {
    RadioAddress([0xE7, 0xE7, 0xE7, 0xE7, (i + 1) as u8])
}

fn encode(packet: &Uplink) -> Result<Vec<u8>, SimCheckError> {
    packet
        .to_bytes()
        .map_err(|e| SimCheckError::Encode(format!("{}: {e}", packet.kind())))
}

/// The station side of the check: one radio, the mocap source, virtual time.
struct Station {
    world: SharedWorld,
    radio: SimRadio,
    mocap: SimMocapSource,
    now: Duration,
    answers: Vec<Downlink>,
    addresses: Vec<RadioAddress>,
}

impl Station {
    fn send(&mut self, destination: Destination, packet: &Uplink) -> Result<(), SimCheckError> {
        let bytes = encode(packet)?;
        let outcome = self
            .radio
            .send(self.now, destination, &bytes)
            .map_err(|e| SimCheckError::Transport(e.to_string()))?;
        if let SendOutcome::Acked(ack) = outcome {
            if let Some(d) = ack.downlink.and_then(|b| Downlink::parse(&b).ok()) {
                self.answers.push(d);
            }
        }
        Ok(())
    }

    /// Poll every drone once (null packet) to collect queued answers.
    fn poll_all(&mut self) -> Result<(), SimCheckError> {
        for a in self.addresses.clone() {
            self.send(Destination::Unicast(a), &Uplink::Null)?;
        }
        Ok(())
    }

    /// Broadcast the latest mocap poses (2 per packet).
    fn send_poses(&mut self, frames: &[MocapFrame]) -> Result<(), SimCheckError> {
        let Some(frame) = frames.last() else {
            return Ok(());
        };
        let items: Vec<PackedPose> = frame
            .bodies
            .iter()
            .filter_map(|b| {
                let id = u8::try_from(b.id?).ok()?;
                let q = b.orientation?;
                let q = q.quaternion();
                Some(PackedPose {
                    id,
                    position: [
                        b.position.x as f32,
                        b.position.y as f32,
                        b.position.z as f32,
                    ],
                    quaternion: [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
                })
            })
            .collect();
        for chunk in items.chunks(2) {
            let packet = Uplink::ExtPosePacked(ExtPosePacked {
                items: chunk.to_vec(),
            });
            self.send(Destination::Broadcast, &packet)?;
        }
        Ok(())
    }

    /// One 10 ms station period: mocap poses out, then the world advances 10 ms.
    fn period(&mut self) -> Result<(), SimCheckError> {
        let frames = self
            .mocap
            .poll(self.now)
            .map_err(|e| SimCheckError::Setup(e.to_string()))?;
        self.send_poses(&frames)?;
        for _ in 0..10 {
            self.world
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .step(0.001);
            self.now += Duration::from_millis(1);
            // Mocap exposures happen on the world clock; capture them as they come.
            let more = self
                .mocap
                .poll(self.now)
                .map_err(|e| SimCheckError::Setup(e.to_string()))?;
            if !more.is_empty() {
                self.send_poses(&more)?;
            }
        }
        Ok(())
    }

    fn run_for(&mut self, seconds: f64) -> Result<(), SimCheckError> {
        let periods = crate::model::saturating_count(seconds * 100.0);
        for _ in 0..periods {
            self.period()?;
        }
        Ok(())
    }
}

fn build_station(n: usize, seed: u64) -> Result<Station, SimCheckError> {
    let specs: Vec<SimDroneSpec> = (0..n)
        .map(|i| {
            SimDroneSpec::new(
                &format!("cf{}", i + 1),
                address(i),
                80,
                Vec3::new(i as f64 * 1.5, 0.0, 0.0),
            )
        })
        .collect();
    let mut params = SimFirmwareParams::default();
    params.estimator.mode = EstimatorMode::ExternalPose;
    let world =
        World::new(&specs, params, seed).map_err(|e| SimCheckError::Setup(e.to_string()))?;
    let world = Arc::new(Mutex::new(world));
    let radio = SimRadio::new(world.clone(), SimRadioConfig::on_channel(80, seed));
    let mocap = SimMocapSource::new(world.clone(), SimMocapConfig::default(), seed)
        .map_err(|e| SimCheckError::Setup(e.to_string()))?;
    Ok(Station {
        world,
        radio,
        mocap,
        now: Duration::ZERO,
        answers: Vec::new(),
        addresses: (0..n).map(address).collect(),
    })
}

fn set_param(group: &str, name: &str, value: u8) -> Uplink {
    Uplink::ParamSetByName(ParamSetByName {
        group: group.to_string(),
        name: name.to_string(),
        value: ParamValue::U8(value),
    })
}

/// Fly the check flight and measure it.
pub fn fly_check(args: &SimCheckArgs) -> Result<SimCheckReport, SimCheckError> {
    if args.drones == 0 || args.drones > 200 {
        return Err(SimCheckError::BadDroneCount {
            flag: "--drones",
            count: args.drones,
        });
    }
    for (name, value) in [
        ("radius", args.radius),
        ("circle-s", args.circle_s),
        ("max-rms-m", args.max_rms_m),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(SimCheckError::BadNumber { name, value });
        }
    }
    let n = args.drones;
    let mut st = build_station(n, args.seed)?;

    // 1. Configure (poses are already streaming by broadcast).
    st.run_for(0.3)?;
    for a in st.addresses.clone() {
        st.send(
            Destination::Unicast(a),
            &set_param("stabilizer", "controller", 5),
        )?;
        st.send(
            Destination::Unicast(a),
            &set_param("stabilizer", "estimator", 2),
        )?;
        st.send(
            Destination::Unicast(a),
            &set_param("kalman", "resetEstimation", 1),
        )?;
    }
    st.run_for(0.1)?;
    for _ in 0..3 {
        st.poll_all()?;
    }
    let param_answers_ok = st
        .answers
        .iter()
        .filter(|d| matches!(d, Downlink::ParamSetByNameAnswer(a) if a.error == 0))
        .count();
    st.run_for(0.5)?;

    // 2. Takeoff by broadcast.
    let takeoff = Uplink::Takeoff(TakeoffLand {
        group_mask: 0,
        height: 1.0,
        yaw: 0.0,
        use_current_yaw: true,
        duration: 2.0,
    });
    for _ in 0..3 {
        st.send(Destination::Broadcast, &takeoff)?;
    }
    st.run_for(3.5)?;

    // 3. Streamed full-state circle around (x_i − r, 0, 1), starting at the hover point.
    let r = args.radius;
    let omega = 1.0;
    let starts: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new(i as f64 * 1.5, 0.0, 1.0))
        .collect();
    let circle = |start: Vec3, t: f64| {
        let c = start - Vec3::new(r, 0.0, 0.0);
        let (s, co) = (omega * t).sin_cos();
        (
            c + Vec3::new(r * co, r * s, 0.0),
            Vec3::new(-r * omega * s, r * omega * co, 0.0),
            Vec3::new(-r * omega * omega * co, -r * omega * omega * s, 0.0),
        )
    };
    let mut sum_sq = vec![0.0; n];
    let mut max_err = vec![0.0f64; n];
    let mut samples = 0u64;
    let periods = crate::model::saturating_count(args.circle_s * 100.0);
    for k in 0..periods {
        let t = k as f64 * 0.01;
        if k % 2 == 0 {
            for (i, start) in starts.iter().enumerate() {
                let (p, v, a) = circle(*start, t);
                let to_f32 = |x: Vec3| [x.x as f32, x.y as f32, x.z as f32];
                let packet = Uplink::FullState(FullState {
                    position: to_f32(p),
                    velocity: to_f32(v),
                    acceleration: to_f32(a),
                    quaternion: [0.0, 0.0, 0.0, 1.0],
                    angular_rate: [0.0; 3],
                });
                st.send(Destination::Unicast(address(i)), &packet)?;
            }
        }
        st.period()?;
        let t_after = t + 0.01;
        if t_after > 2.0 {
            let states = st
                .world
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .true_states();
            for (i, start) in starts.iter().enumerate() {
                let (p, _, _) = circle(*start, t_after);
                let e = (states[i].position - p).norm();
                sum_sq[i] += e * e;
                max_err[i] = max_err[i].max(e);
            }
            samples += 1;
        }
    }

    // 4. Back to the start with HL, hand over, land.
    for (i, start) in starts.iter().enumerate() {
        let go_to = Uplink::GoTo(GoTo {
            group_mask: 0,
            relative: false,
            linear: false,
            position: [start.x as f32, start.y as f32, start.z as f32],
            yaw: 0.0,
            duration: 2.0,
        });
        st.send(Destination::Unicast(address(i)), &go_to)?;
        st.send(
            Destination::Unicast(address(i)),
            &Uplink::NotifySetpointStop(NotifySetpointStop { remain_valid_ms: 0 }),
        )?;
    }
    st.run_for(2.5)?;
    let land = Uplink::Land(TakeoffLand {
        group_mask: 0,
        height: 0.0,
        yaw: 0.0,
        use_current_yaw: true,
        duration: 2.5,
    });
    for _ in 0..3 {
        st.send(Destination::Broadcast, &land)?;
    }
    st.run_for(4.0)?;

    let world = st.world.lock().unwrap_or_else(|p| p.into_inner());
    let tracking: Vec<(String, f64, f64)> = world
        .drones()
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let rms = (sum_sq[i] / samples.max(1) as f64).sqrt();
            (d.spec.name.clone(), rms, max_err[i])
        })
        .collect();
    let landed: Vec<bool> = world
        .drones()
        .iter()
        .map(|d| {
            d.firmware.true_state().position.z == 0.0 && d.firmware.motor_commands() == [0.0; 4]
        })
        .collect();
    let locked: Vec<bool> = world
        .drones()
        .iter()
        .map(|d| d.firmware.supervisor().is_locked())
        .collect();
    let expected = 3 * n;
    let passed = tracking.iter().all(|t| t.1 < args.max_rms_m)
        && param_answers_ok == expected
        && landed.iter().all(|&l| l)
        && !locked.iter().any(|&l| l);
    Ok(SimCheckReport {
        tracking,
        param_answers_ok,
        param_answers_expected: expected,
        landed,
        locked,
        packets_sent: {
            let s = st.radio.stats();
            s.unicast_sent + s.broadcast_sent
        },
        passed,
    })
}

/// CPU time of this thread, s (the machine may be shared, so wall clock alone overstates
/// the cost). `None` if the OS refuses.
fn thread_cpu_seconds() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes into it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (rc == 0).then_some(ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// Benchmark result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchResult {
    pub simulated_s: f64,
    pub wall_s: f64,
    pub cpu_s: Option<f64>,
    /// Largest distance of any drone from its hover point at the end, m.
    pub max_hover_error_m: f64,
}

/// Real-time factor of `drones` hovering for `seconds` (simulated), one thread: world
/// stepping, mocap frames and their broadcast, full-state setpoints at 50 Hz per drone.
pub fn bench_hover(drones: usize, seconds: f64, seed: u64) -> Result<BenchResult, SimCheckError> {
    if drones == 0 || drones > 200 {
        return Err(SimCheckError::BadDroneCount {
            flag: "--bench-drones",
            count: drones,
        });
    }
    let mut st = build_station(drones, seed)?;
    // Start every drone hovering at its station.
    {
        let mut world = st.world.lock().unwrap_or_else(|p| p.into_inner());
        for i in 0..drones {
            if let Some(cf) = world.drone_mut(i) {
                let params = cf.true_state();
                let mut state = *params;
                state.position.z = 1.0;
                let quad = crate::sim::quadrotor::QuadrotorParams::default();
                state.motor_forces = [quad.mass * quad.gravity / 4.0; 4];
                cf.set_true_state(state);
            }
        }
    }
    let hover: Vec<Vec<u8>> = (0..drones)
        .map(|i| {
            encode(&Uplink::FullState(FullState {
                position: [i as f32 * 1.5, 0.0, 1.0],
                ..FullState::default()
            }))
        })
        .collect::<Result<_, _>>()?;
    let periods = crate::model::saturating_count(seconds * 100.0);
    let started = Instant::now();
    let cpu_started = thread_cpu_seconds();
    for k in 0..periods {
        if k % 2 == 0 {
            for (i, packet) in hover.iter().enumerate() {
                st.radio
                    .send(st.now, Destination::Unicast(address(i)), packet)
                    .map_err(|e| SimCheckError::Transport(e.to_string()))?;
            }
        }
        st.period()?;
        if k == 0 {
            // The first poses have arrived: jump the estimators there.
            for a in st.addresses.clone() {
                st.send(
                    Destination::Unicast(a),
                    &set_param("kalman", "resetEstimation", 1),
                )?;
            }
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let max_hover_error_m = st
        .world
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .true_states()
        .iter()
        .enumerate()
        .map(|(i, s)| (s.position - Vec3::new(i as f64 * 1.5, 0.0, 1.0)).norm())
        .fold(0.0, f64::max);
    let cpu_s = match (cpu_started, thread_cpu_seconds()) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    Ok(BenchResult {
        simulated_s: periods as f64 / 100.0,
        wall_s,
        cpu_s,
        max_hover_error_m,
    })
}

pub fn run(args: SimCheckArgs) -> CliResult {
    if args.bench {
        let r = match bench_hover(args.bench_drones, args.bench_s, args.seed) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("flockd sim-check: {e}");
                return Ok(ExitCode::from(2));
            }
        };
        println!(
            "bench: {} drones hovering, {:.1} s simulated on one thread in {:.3} s wall clock: \
             real-time factor {:.1}x",
            args.bench_drones,
            r.simulated_s,
            r.wall_s,
            r.simulated_s / r.wall_s.max(1e-9)
        );
        if let Some(cpu) = r.cpu_s {
            println!(
                "bench: {cpu:.3} s of thread CPU time: real-time factor {:.1}x per core",
                r.simulated_s / cpu.max(1e-9)
            );
        }
        println!(
            "bench: largest hover error at the end {:.1} mm",
            r.max_hover_error_m * 1000.0
        );
        return Ok(ExitCode::SUCCESS);
    }
    let report = match fly_check(&args) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("flockd sim-check: {e}");
            return Ok(ExitCode::from(2));
        }
    };
    println!(
        "sim-check: {} drones, takeoff (HL broadcast) → full-state circle r = {} m at 1 rad/s \
         streamed at 50 Hz for {} s → HL land; all over CRTP on the loopback transport \
         ({} packets)",
        args.drones, args.radius, args.circle_s, report.packets_sent
    );
    println!(
        "params set by name: {}/{} answered OK",
        report.param_answers_ok, report.param_answers_expected
    );
    for (i, (name, rms, max)) in report.tracking.iter().enumerate() {
        println!(
            "{name}: tracking RMS {:.1} mm, max {:.1} mm; landed {}; locked {}",
            rms * 1000.0,
            max * 1000.0,
            report.landed[i],
            report.locked[i]
        );
    }
    if report.passed {
        println!(
            "PASS (RMS < {:.1} mm, all landed, none locked)",
            args.max_rms_m * 1000.0
        );
        Ok(ExitCode::SUCCESS)
    } else {
        println!(
            "FAIL (RMS limit {:.1} mm, all must land unlocked)",
            args.max_rms_m * 1000.0
        );
        Ok(ExitCode::from(1))
    }
}

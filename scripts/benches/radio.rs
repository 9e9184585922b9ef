//! Radio bench: the real Crazyradio transport code against the fake dongle.
//!
//! 1. Packet mix (printed first, virtual time, deterministic): the station's per-radio
//!    scheduler (`station::scheduler::RadioScheduler`) feeding a `CrazyradioTransport`
//!    over the fake Crazyradio 2.0 in inline mode, for 8 to 32 drones on one radio
//!    with 50 Hz full-state setpoints and 100 Hz mocap poses requested (every drone's
//!    setpoint and pose handed over at the same instant), under the 1 300 packets/s inline
//!    budget (the rate Bitcraze published for a Crazyradio 2.0 in inline mode). The
//!    scheduler is paced as the station paces it: staggered slots at the rates
//!    `station::rate_plan` grants, with the default policy (poses yield first, floors
//!    20 Hz setpoints and 30 Hz poses). Printed: packets/s by class and the slowest
//!    drone's setpoint and pose rates.
//! 2. Flocking flights, three ways (printed second, virtual time, deterministic):
//!    `flockd sim`'s run (station core, sim transport over CRTP, simulated firmware and
//!    quadrotors) of N drones on one radio (a grid 1 m apart, the flockd MFA preset with
//!    k = 5 in the plane, 20 s of flocking, seeds 7, 11 and 23), with 50 Hz full-state
//!    streaming (the rates `station::rate_plan` grants, or "does not fit" when even the
//!    floors do not), in trajectory mode with one linear HL go-to per drone per 5 Hz
//!    planning period, and in trajectory mode with one polynomial piece per drone per
//!    period (memory writes and a start). Printed per (N, way), mean ± half-range over the
//!    seeds: granted pose Hz per drone, measured poses and plan packets per drone per
//!    second over the flock (the lowest over the seeds; from the radio's packet counts),
//!    commands not acked (sum), rms / max distance between each drone and the shaped plan
//!    it should fly, the flock metrics averaged over the last half of the flock (d_nn,
//!    D_v^nb, order, mean speed), the smallest distance between two drones and the
//!    collisions (< 0.2 m, sum). `RADIO_BENCH_DRONES=12,40` picks the swarm sizes.
//! 3. Criterion: CPU cost per packet of the transport (plus the fake dongle's own work:
//!    an upper bound) — inline unicast with safelink, inline broadcast, legacy unicast
//!    with re-addressing between two drones.
//!
//! Run: `cargo bench --bench radio` (add `-- --quick` for a short run).

use std::time::Duration;

use criterion::{black_box, Criterion};
use firmware_protocol::link::safelink::ENABLE_PACKET;
use flockd::config::{FlockdConfig, StreamingMode, TrajectoryCommand};
use flockd::drive::sim::{run_sim, SimOptions};
use flockd::model::{DroneIndex, Quat, Vec3};
use flockd::station::config::RatesConfig;
use flockd::station::packets::encode_poses;
use flockd::station::scheduler::{PoseItem, Priority, RadioScheduler};
use flockd::transport::crazyradio::fake::{AirReply, FakeDongle, FakeKind};
use flockd::transport::crazyradio::{CrazyradioConfig, CrazyradioTransport};
use flockd::transport::{Destination, RadioAddress, SendOutcome, Transport};

const CR2: FakeKind = FakeKind::Crazyradio2 { bcd: 0x0504 };
const FULL_STATE: [u8; 30] = [
    0x7C, 0x06, 0, 0, 0, 0, 0xE8, 0x03, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    0, 0,
];

fn address(i: usize) -> [u8; 5] {
    [0xE7, 0xE7, 0xE7, 0xE7, i as u8 + 1]
}

/// A fake drone side: acks every unicast, echoes the safelink handshake, idles with a
/// null packet carrying the expected down bit.
fn air() -> impl FnMut(&flockd::transport::crazyradio::fake::AirPacket) -> AirReply + Send {
    move |p| {
        if p.payload == ENABLE_PACKET {
            AirReply::ack(&ENABLE_PACKET)
        } else {
            AirReply::ack(&[0xF3 | (p.payload[0] & 0x04)])
        }
    }
}

fn open(kind: FakeKind) -> (CrazyradioTransport<FakeDongle>, FakeDongle) {
    let fake = FakeDongle::with_air(kind, air());
    let t = CrazyradioTransport::open(fake.clone(), "radio://0/80/2M", CrazyradioConfig::default())
        .expect("fake dongle opens");
    fake.stop_recording();
    (t, fake)
}

struct Mix {
    drones: usize,
    setpoints_per_s: f64,
    pose_packets_per_s: f64,
    /// The slowest drone's setpoints per second.
    setpoint_hz_per_drone: f64,
    /// The slowest drone's poses per second.
    pose_hz_per_drone: f64,
    acked: u64,
}

/// Run the scheduler + transport for `seconds` of virtual time at 1 ms resolution.
fn packet_mix(n: usize, setpoint_hz: u64, pose_hz: u64, seconds: u64) -> Mix {
    let (mut t, _fake) = open(CR2);
    let drones: Vec<(DroneIndex, [u8; 5])> = (0..n).map(|i| (DroneIndex(i), address(i))).collect();
    for (_, a) in &drones {
        t.connect(Duration::ZERO, RadioAddress(*a))
            .expect("fake connect");
    }
    let rates = RatesConfig {
        setpoint_hz: setpoint_hz as f64,
        pose_hz: pose_hz as f64,
        ..RatesConfig::default()
    };
    let budget = t.budget_packets_per_s();
    let plan = rates.plan(n, budget);
    let mut sched =
        RadioScheduler::new(0, budget, drones, encode_poses).paced(plan.setpoint_hz, plan.pose_hz);
    let mut next_id = 0u64;
    let mut setpoints = 0u64;
    let mut pose_packets = 0u64;
    let mut setpoints_of = vec![0u64; n];
    let mut poses_of = vec![0u64; n];
    let mut acked = 0u64;
    let total_ms = seconds * 1000;
    for ms in 0..total_ms {
        let now = Duration::from_millis(ms);
        if ms.is_multiple_of(1000 / setpoint_hz) {
            for i in 0..n {
                sched.set_setpoint(now, DroneIndex(i), FULL_STATE.to_vec());
            }
        }
        if ms.is_multiple_of(1000 / pose_hz) {
            for i in 0..n {
                sched.set_pose(
                    now,
                    DroneIndex(i),
                    PoseItem {
                        id: address(i)[4],
                        position: Vec3::new(i as f64 * 0.5, 0.0, 1.0),
                        orientation: Quat::identity(),
                    },
                );
            }
        }
        for packet in sched.poll(now, &mut next_id) {
            let outcome = t
                .send(now, packet.destination(), &packet.bytes)
                .expect("fake send");
            if matches!(outcome, SendOutcome::Acked(_)) {
                acked += 1;
            }
            match packet.priority {
                Priority::Setpoint => {
                    setpoints += 1;
                    for d in &packet.drones {
                        setpoints_of[d.0] += 1;
                    }
                }
                Priority::Pose => {
                    pose_packets += 1;
                    for d in &packet.drones {
                        poses_of[d.0] += 1;
                    }
                }
                _ => {}
            }
            sched.report(packet.priority, &outcome);
        }
    }
    let s = seconds as f64;
    Mix {
        drones: n,
        setpoints_per_s: setpoints as f64 / s,
        pose_packets_per_s: pose_packets as f64 / s,
        setpoint_hz_per_drone: setpoints_of.iter().min().copied().unwrap_or(0) as f64 / s,
        pose_hz_per_drone: poses_of.iter().min().copied().unwrap_or(0) as f64 / s,
        acked,
    }
}

fn print_packet_mix() {
    println!("packet mix on one Crazyradio 2.0 (inline, budget 1300 packets/s), requested 50 Hz setpoints + 100 Hz poses, 4 s virtual time:");
    println!(
        "drones  setpoint pkt/s  pose pkt/s  total pkt/s  min setpoint Hz/drone  min pose Hz/drone"
    );
    for n in [8, 10, 11, 12, 13, 16, 24, 32] {
        let m = packet_mix(n, 50, 100, 4);
        println!(
            "{:>6}  {:>14.1}  {:>10.1}  {:>11.1}  {:>21.1}  {:>17.1}",
            m.drones,
            m.setpoints_per_s,
            m.pose_packets_per_s,
            m.setpoints_per_s + m.pose_packets_per_s,
            m.setpoint_hz_per_drone,
            m.pose_hz_per_drone
        );
        black_box(m.acked);
    }
    println!("budget arithmetic (Bitcraze's published inline-mode rate, 1300 packets/s): N drones need N*50 + ceil(N/2)*100 packets/s; streaming may use 95 % (1235), which holds up to N = 12");
}

/// N drones on one radio: a grid 1 m apart, MFA flockd preset, k = 5, in the plane.
fn flight_config(n: usize, mode: Mode, seed: u64) -> Result<FlockdConfig, String> {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut text = format!(
        "[[radios]]\nname = \"radio0\"\nuri = \"sim://0\"\n\n\
         [flocking]\ncontroller = \"mfa\"\npreset = \"flockd\"\nk = 5\ndims = 2\n\n\
         [flight]\nheight_m = 1.0\nmission_duration_s = {FLOCK_S:.1}\n\n\
         [geofence]\nmin = [-20.0, -20.0, 0.0]\nmax = [20.0, 20.0, 2.5]\n\n\
         [sim]\nseed = {seed}\n\n",
    );
    text.push_str(&format!(
        "[streaming]\nmode = \"{}\"\ntrajectory_command = \"{}\"\n\n",
        mode.0.name(),
        mode.1.name()
    ));
    for i in 0..n {
        let (x, y) = ((i % side) as f64, (i / side) as f64);
        text.push_str(&format!(
            "[[drones]]\nname = \"cf{}\"\nuri = \"sim://0/E7E7E7E7{:02X}\"\ninitial_position = [{:.1}, {:.1}, 0.0]\n\n",
            i + 1,
            i + 1,
            x - side as f64 / 2.0,
            y - side as f64 / 2.0
        ));
    }
    FlockdConfig::from_toml_str(&text, "bench").map_err(|e| e.to_string())
}

/// How plans reach the drones: streaming mode and, in trajectory mode, the command.
type Mode = (StreamingMode, TrajectoryCommand);

/// The three ways compared: full-state streaming, linear go-tos, polynomial pieces.
const MODES: [Mode; 3] = [
    (StreamingMode::FullState, TrajectoryCommand::GoTo),
    (StreamingMode::Trajectory, TrajectoryCommand::GoTo),
    (StreamingMode::Trajectory, TrajectoryCommand::Polynomial),
];

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        (StreamingMode::FullState, _) => "full state",
        (StreamingMode::Trajectory, TrajectoryCommand::GoTo) => "go-to",
        (StreamingMode::Trajectory, TrajectoryCommand::Polynomial) => "polynomial",
    }
}

/// Seconds of flocking per flight.
const FLOCK_S: f64 = 20.0;
/// The seeds every (drones, mode) cell is flown with.
const SEEDS: [u64; 3] = [7, 11, 23];

/// One flight's numbers; the flock metrics are means over the last half of the flock
/// phase (100 ms samples of the flocking drones' true states).
struct Flight {
    granted_pose_hz: f64,
    poses_hz: f64,
    plan_packets_hz: f64,
    not_acked: u64,
    track_rms: f64,
    track_max: f64,
    d_nn: f64,
    dv_nb: f64,
    order: f64,
    mean_speed: f64,
    min_sep: f64,
    collisions: usize,
}

fn fly(n: usize, mode: Mode, seed: u64) -> Result<Flight, String> {
    let config = flight_config(n, mode, seed).map_err(|e| format!("does not fit: {e}"))?;
    let granted_pose_hz = config.radio_loads().map_or(0.0, |l| l[0].plan.pose_hz);
    let report =
        run_sim(&config, &SimOptions::default()).map_err(|e| format!("sim failed: {e}"))?;
    let radio = &report.radios[0];
    let per_drone = |per_s: f64| per_s / n as f64;
    // Poses are packed two per packet; plan packets are the full-state setpoints, or the
    // high-level commands less the e-stop keep-alive (2 repeats every 250 ms).
    let plan_packets_hz = match mode.0 {
        StreamingMode::FullState => per_drone(radio.flock_setpoints_per_s),
        StreamingMode::Trajectory => per_drone(radio.flock_commands_per_s - 8.0),
    };
    let samples = &report.flock_samples;
    let half = samples.first().map_or(0.0, |s| s.0)
        + (samples.last().map_or(0.0, |s| s.0) - samples.first().map_or(0.0, |s| s.0)) / 2.0;
    let steady: Vec<_> = samples
        .iter()
        .filter(|s| s.0 >= half)
        .map(|s| s.1)
        .collect();
    let mean = |f: &dyn Fn(&flockd::flocking::metrics::SwarmMetrics) -> f64| {
        steady.iter().map(f).sum::<f64>() / steady.len().max(1) as f64
    };
    Ok(Flight {
        granted_pose_hz,
        poses_hz: per_drone(radio.flock_poses_per_s * 2.0),
        plan_packets_hz,
        not_acked: radio.stats.stats.command.no_ack,
        track_rms: report.tracking_error_rms_m,
        track_max: report.tracking_error_max_m,
        d_nn: mean(&|m| m.nearest_neighbour_spacing),
        dv_nb: mean(&|m| m.neighbour_velocity_difference),
        order: mean(&|m| m.order_parameter),
        mean_speed: mean(&|m| m.mean_speed),
        min_sep: report.min_separation_m,
        collisions: report.collisions,
    })
}

/// `mean ± half-range` of one column over the seeds.
fn spread(flights: &[Flight], f: impl Fn(&Flight) -> f64, digits: usize) -> String {
    let v: Vec<f64> = flights.iter().map(f).collect();
    let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{mean:.digits$}±{:.digits$}", (hi - lo) / 2.0)
}

fn print_flights() {
    println!(
        "\nflocking flights on one simulated radio (budget 1300 packets/s), N drones, flockd MFA preset k = 5, 2D, {FLOCK_S} s of flocking, seeds {SEEDS:?}; mean±half-range over the seeds, flock metrics averaged over the last half of the flock:"
    );
    println!("drones  mode        granted pose Hz  poses Hz/drone  plan pkt/s/drone  not acked  track rms/max m  d_nn m     D_v^nb m/s   order        speed m/s    min sep m  collisions");
    let sizes: Vec<usize> = std::env::var("RADIO_BENCH_DRONES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![12, 24, 32, 40, 50]);
    for n in sizes {
        for mode in MODES {
            let flights: Result<Vec<Flight>, String> =
                SEEDS.iter().map(|&seed| fly(n, mode, seed)).collect();
            let flights = match flights {
                Ok(f) => f,
                Err(e) => {
                    println!("{n:>6}  {:<10}  {e}", mode_name(mode));
                    continue;
                }
            };
            println!(
                "{:>6}  {:<10}  {:>15.1}  {:>14.1}  {:>16.1}  {:>9}  {:>7}/{:<7}  {:<9}  {:<11}  {:<11}  {:<11}  {:>9.3}  {:>10}",
                n,
                mode_name(mode),
                flights[0].granted_pose_hz,
                flights.iter().map(|f| f.poses_hz).fold(f64::INFINITY, f64::min),
                flights.iter().map(|f| f.plan_packets_hz).fold(f64::INFINITY, f64::min),
                flights.iter().map(|f| f.not_acked).sum::<u64>(),
                spread(&flights, |f| f.track_rms, 3),
                spread(&flights, |f| f.track_max, 3),
                spread(&flights, |f| f.d_nn, 2),
                spread(&flights, |f| f.dv_nb, 3),
                spread(&flights, |f| f.order, 3),
                spread(&flights, |f| f.mean_speed, 3),
                flights.iter().map(|f| f.min_sep).fold(f64::INFINITY, f64::min),
                flights.iter().map(|f| f.collisions).sum::<usize>()
            );
        }
    }
}

fn per_packet_cost(c: &mut Criterion) {
    let mut group = c.benchmark_group("crazyradio_transport_per_packet");
    let (mut t, _fake) = open(CR2);
    let drone = RadioAddress(address(0));
    t.connect(Duration::ZERO, drone).expect("connect");
    let mut now = Duration::ZERO;
    group.bench_function("inline_unicast_full_state_safelink", |b| {
        b.iter(|| {
            now += Duration::from_micros(770);
            black_box(
                t.send(now, Destination::Unicast(drone), black_box(&FULL_STATE))
                    .expect("send"),
            )
        })
    });
    let pose = encode_poses(&[
        PoseItem {
            id: 1,
            position: Vec3::new(0.1, 0.2, 0.3),
            orientation: Quat::identity(),
        },
        PoseItem {
            id: 2,
            position: Vec3::new(-0.1, 0.2, 0.3),
            orientation: Quat::identity(),
        },
    ]);
    group.bench_function("inline_broadcast_packed_poses", |b| {
        b.iter(|| {
            black_box(
                t.send(now, Destination::Broadcast, black_box(&pose))
                    .expect("send"),
            )
        })
    });
    let (mut legacy, _fake) = open(FakeKind::CrazyradioPa);
    let other = RadioAddress(address(1));
    let mut flip = false;
    group.bench_function("legacy_unicast_readdressing_two_drones", |b| {
        b.iter(|| {
            flip = !flip;
            let to = if flip { drone } else { other };
            black_box(
                legacy
                    .send(now, Destination::Unicast(to), black_box(&FULL_STATE))
                    .expect("send"),
            )
        })
    });
    group.finish();
}

fn main() {
    print_packet_mix();
    print_flights();
    let mut c = Criterion::default().configure_from_args();
    per_packet_cost(&mut c);
    c.final_summary();
}

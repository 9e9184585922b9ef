//! `flockd flock`: fly a point-mass (double-integrator) swarm with one or more controllers on
//! the same seed and scenario; write metrics per planning tick to CSV, a summary
//! JSON, and the paper's pictures as SVG.
//!
//! Outputs in `--out` (default `flock-out/`; `metrics_*.csv` files of earlier runs with other
//! controllers are removed, so the directory holds one run):
//! - `metrics_<controller>.csv`: one row per tick (time, every `SwarmMetrics` field,
//!   whole-swarm planning time, mean sweeps and final KL);
//! - `summary.json`: per controller, the means over the last `--window` seconds (20 s; the
//!   whole run when shorter, `window.seconds` says how long the window really was) of
//!   every metric of `flocking::metrics`, cohesion (max components, max distance to the
//!   centroid), separation (d_min on sub-steps, the window's 1st percentile of
//!   nearest-neighbour distances), order while moving, and the time to converge;
//! - `snapshots.svg` (as the paper's Fig. 3): the first controller at 0, 10, 20, 30, 40 s with 5 s trails;
//! - `distance_velocity.svg` (as the paper's Fig. 4c–f): D̄ and D_v over time, one line per controller;
//! - with `--convergence`: `convergence.svg` (as the paper's Fig. 4a, b): KL per sweep for k = 3, 5, 7 and
//!   solve time per neighbourhood against labels (2D: 9, 25, 49, 81, 121; 3D: 27, 125) for
//!   each k, measured over `--duration` seconds of the MFA swarm (first controller's preset).
//!
//! Controllers: `mfa:released`, `mfa:paper`, `mfa:flockd` (or `mfa` = flockd), `vicsek`,
//! `boids`, `olfati_saber`, comma separated. `--param KEY=VALUE` overrides a
//! `[flocking.params]` key for all of them. The roost is fixed at the origin, or moves with
//! `--migrate VX,VY[,VZ]` (constant velocity from the origin) or `--waypoints` at `--speed`
//! (`flocking::RoostPath`; every controller is given the roost at the start of each period).
//! `--suite` runs the benchmark grid instead (`flock_suite`). A progress bar shows on a
//! terminal.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, IntoDrawingArea};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::CliResult;
use crate::config::ranges::{self, count_flag, float_flag, u64_flag};
use crate::flocking::metrics::{convergence_time, nearest_distances, quantile, SwarmMetrics};
use crate::flocking::plots::{
    convergence_svg, draw_convergence, draw_snapshots, draw_time_series, snapshots_size,
    snapshots_svg, time_series_svg, PlotError, Series, SnapshotFrame, CONVERGENCE_SIZE,
    TIME_SERIES_SIZE,
};
use crate::flocking::pointmass::{initial_states, PointMassSwarm};
use crate::flocking::{
    build_controller, Controller, ControllerConfig, ControllerKind, MfaController, ParamOverrides,
    PlannerPath, Preset, RoostPath,
};
use crate::model::Vec3;

/// Examples under `flockd flock --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd flock --controllers mfa:flockd --robots 10 --k 3 --out flock-out
  flockd flock --controllers mfa:flockd,mfa:released,vicsek,boids,olfati_saber --duration 60
  flockd flock --convergence --controllers mfa:flockd --robots 10 --duration 10
  flockd flock --migrate 0.3,0.1 --param roost_weight=3
  flockd flock --suite --suite-robots 10,50 --suite-seeds 2";

#[derive(Debug, Clone, clap::Args)]
pub struct FlockArgs {
    /// Comma-separated controllers (`mfa:released`, `mfa:paper`, `mfa:flockd`, `vicsek`,
    /// `boids`, `olfati_saber`).
    #[arg(long, default_value = "mfa:flockd,vicsek")]
    pub controllers: String,
    /// Robots in the swarm (random starts at rest).
    #[arg(long, default_value_t = 10, value_parser = count_flag(&ranges::FLOCK_ROBOTS))]
    pub robots: usize,
    /// Planar (2) or spatial (3) flocking.
    #[arg(long, default_value_t = 2, value_parser = count_flag(&ranges::FLOCK_DIMS))]
    pub dims: usize,
    /// Arena side (m); default 20 m, or 20·√(N/10) m for N > 10 (the paper's density).
    #[arg(long, value_parser = float_flag(&ranges::FLOCK_ARENA))]
    pub arena: Option<f64>,
    /// Neighbours per robot (k-nearest neighbourhood).
    #[arg(long, default_value_t = 3, value_parser = count_flag(&ranges::FLOCK_K))]
    pub k: usize,
    /// Lattice size m^dims (9, 25, 49, 81, 121 in 2D; 27, 125 in 3D).
    #[arg(long, default_value_t = 25, value_parser = count_flag(&ranges::FLOCK_LABELS))]
    pub labels: usize,
    /// Seed of the random start.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulated seconds.
    #[arg(long, default_value_t = 60.0, value_parser = float_flag(&ranges::FLOCK_DURATION))]
    pub duration: f64,
    /// Seconds at the end of the run the summary averages over (the whole run if shorter).
    #[arg(long, default_value_t = 20.0, value_parser = float_flag(&ranges::FLOCK_WINDOW))]
    pub window: f64,
    /// Integration sub-steps per planning period (collisions are checked on each).
    #[arg(long, default_value_t = 10, value_parser = count_flag(&ranges::FLOCK_SUBSTEPS))]
    pub substeps: usize,
    /// Override a `[flocking.params]` key for every controller, `KEY=VALUE` (TOML value),
    /// repeatable: `--param roost_weight=3 --param schedule=\"sequential\"`.
    #[arg(long = "param", value_name = "KEY=VALUE")]
    pub params: Vec<String>,
    /// Move the roost from the origin at a constant velocity (m/s): `VX,VY[,VZ]`.
    #[arg(long, value_name = "VX,VY[,VZ]", conflicts_with = "waypoints")]
    pub migrate: Option<String>,
    /// Move the roost along waypoints (m): `X,Y[,Z];X,Y[,Z];…`, at `--speed`.
    #[arg(long, value_name = "X,Y[,Z];…")]
    pub waypoints: Option<String>,
    /// Roost speed along `--waypoints` (m/s).
    #[arg(long, default_value_t = 0.3, value_parser = float_flag(&ranges::FLOCK_SPEED))]
    pub speed: f64,
    /// Loop the waypoints (back to the first after the last).
    #[arg(long)]
    pub cyclic: bool,
    /// Directory for the CSV metrics, `summary.json` and the pictures (created if missing).
    #[arg(long, default_value = "flock-out", value_name = "DIR")]
    pub out: PathBuf,
    /// Also draw Fig. 4a, b (KL per sweep, solve time vs labels and k).
    #[arg(long)]
    pub convergence: bool,
    /// Run the benchmark grid instead (robots × dims × seeds, every controller) and write
    /// `suite.md` and `suite.json` to `--out`; see `flockd flock --help` for the grid flags.
    #[arg(long)]
    pub suite: bool,
    /// Suite: swarm sizes.
    #[arg(long, default_value = "10,50,200", value_name = "N,N,…")]
    pub suite_robots: String,
    /// Suite: seconds per swarm size (one per `--suite-robots` entry; `--duration` for all
    /// without it). Large swarms start far apart at the paper's density and need longer.
    #[arg(long, value_name = "S,S,…")]
    pub suite_durations: Option<String>,
    /// Suite: seeds 0..S.
    #[arg(long, default_value_t = 3, value_parser = u64_flag(&ranges::FLOCK_SUITE_SEEDS))]
    pub suite_seeds: u64,
}

/// Summary of one controller's run.
#[derive(Debug, Clone, Serialize)]
pub(super) struct ControllerSummary {
    pub(super) controller: String,
    pub(super) periods: usize,
    pub(super) collision_substeps: usize,
    /// Smallest pair distance on any sub-step of the run (m), the random start included.
    pub(super) minimum_separation: f64,
    /// The same from 5 s on (the start places robots only ≥ 0.5 m apart).
    pub(super) minimum_separation_after_5s: f64,
    /// Time from which the swarm stays one component with D_v^nb ≤ 0.1 m/s (s).
    pub(super) convergence_time_s: Option<f64>,
    /// Over the summary window (the last `--window` seconds).
    pub(super) window: WindowSummary,
    pub(super) mean_planning_ms: f64,
    pub(super) csv: String,
}

/// Window statistics: means unless the name says otherwise.
#[derive(Debug, Clone, Serialize)]
pub(super) struct WindowSummary {
    pub(super) seconds: f64,
    pub(super) average_distance: f64,
    pub(super) nearest_neighbour_spacing: f64,
    pub(super) velocity_difference: f64,
    pub(super) neighbour_velocity_difference: f64,
    pub(super) order_parameter: f64,
    /// Mean order parameter over the samples that move (mean speed ≥ 0.05 m/s); `None`
    /// when none does.
    pub(super) moving_order_parameter: Option<f64>,
    /// Share of samples that move.
    pub(super) moving_fraction: f64,
    pub(super) mean_speed: f64,
    pub(super) mean_centroid_distance: f64,
    pub(super) max_centroid_distance: f64,
    pub(super) max_components: usize,
    /// Max over the window of the cohesion components (pairs closer than 2.5 m linked).
    pub(super) max_cohesion_components: usize,
    /// Smallest sampled pair distance (m).
    pub(super) minimum_separation: f64,
    /// 1st percentile of every robot's nearest-neighbour distance over the window (m).
    pub(super) separation_p01: f64,
}

#[derive(Debug, Serialize)]
struct Summary {
    robots: usize,
    dims: usize,
    arena_m: f64,
    k: usize,
    labels: usize,
    seed: u64,
    duration_s: f64,
    roost: String,
    controllers: Vec<ControllerSummary>,
    pictures: Vec<String>,
}

/// Baselines have no MFA diagnostics: leave those CSV cells empty.
fn blank_if_nan(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x}")
    }
}

fn blank_if_none(x: Option<f64>) -> String {
    x.map(|v| format!("{v}")).unwrap_or_default()
}

pub(super) fn fail(message: String) -> CliResult {
    eprintln!("flockd flock: {message}");
    Ok(ExitCode::from(2))
}

fn per_axis(labels: usize, dims: usize) -> Option<usize> {
    (3..=64)
        .step_by(2)
        .find(|m: &usize| m.checked_pow(dims as u32) == Some(labels))
}

fn parse_controller(spec: &str, base: &ControllerConfig) -> Result<ControllerConfig, String> {
    let mut c = base.clone();
    let (kind, preset) = match spec.trim() {
        "mfa" | "mfa:flockd" => (ControllerKind::Mfa, Preset::Flockd),
        "mfa:paper" => (ControllerKind::Mfa, Preset::Paper),
        "mfa:released" => (ControllerKind::Mfa, Preset::Released),
        "vicsek" => (ControllerKind::Vicsek, Preset::Flockd),
        "boids" => (ControllerKind::Boids, Preset::Flockd),
        "olfati_saber" => (ControllerKind::OlfatiSaber, Preset::Flockd),
        other => return Err(format!("--controllers: unknown controller `{other}` (mfa:released, mfa:paper, mfa:flockd, vicsek, boids, olfati_saber)")),
    };
    c.controller = kind;
    c.preset = preset;
    if preset == Preset::Released {
        // The released code's lattice is fixed (5×5 scaled by ½); keep it.
        c.params.d_u = None;
        c.params.u_max = None;
    }
    Ok(c)
}

/// `--param KEY=VALUE` lines as `[flocking.params]` overrides (later keys win).
fn parse_params(items: &[String]) -> Result<ParamOverrides, String> {
    let mut table = toml::Table::new();
    for item in items {
        let Some((key, value)) = item.split_once('=') else {
            return Err(format!("--param {item}: expected KEY=VALUE"));
        };
        let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .ok_or_else(|| format!("--param {item}: `{value}` is not a TOML value"))?;
        table.insert(key.trim().to_string(), value);
    }
    ParamOverrides::deserialize(toml::Value::Table(table)).map_err(|e| format!("--param: {e}"))
}

/// Comma-separated finite numbers, 2 or 3 of them, as a vector (z = 0 when absent).
fn parse_vector(text: &str, what: &str) -> Result<Vec3, String> {
    let parts: Result<Vec<f64>, _> = text.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match parts {
        Ok(p) if (2..=3).contains(&p.len()) && p.iter().all(|x| x.is_finite()) => {
            Ok(Vec3::new(p[0], p[1], p.get(2).copied().unwrap_or(0.0)))
        }
        _ => Err(format!(
            "{what} `{text}`: expected 2 or 3 comma-separated finite numbers"
        )),
    }
}

/// The roost path of `--migrate` / `--waypoints` (fixed at the origin without either).
fn parse_roost(args: &FlockArgs) -> Result<RoostPath, String> {
    if let Some(v) = &args.migrate {
        let velocity = parse_vector(v, "--migrate")?;
        return RoostPath::new_migration(Vec3::zeros(), velocity).map_err(|e| e.to_string());
    }
    if let Some(w) = &args.waypoints {
        let points = w
            .split(';')
            .filter(|p| !p.trim().is_empty())
            .map(|p| parse_vector(p, "--waypoints"))
            .collect::<Result<Vec<_>, _>>()?;
        return RoostPath::new_waypoints(points, args.speed, args.cyclic)
            .map_err(|e| format!("--waypoints / --speed: {e}"));
    }
    Ok(RoostPath::Fixed(Vec3::zeros()))
}

/// Everything one `flock` run (or one suite cell) needs, validated.
pub(super) struct Scenario {
    pub(super) robots: usize,
    pub(super) dims: usize,
    pub(super) k: usize,
    pub(super) seed: u64,
    pub(super) duration: f64,
    pub(super) window: f64,
    pub(super) substeps: usize,
    pub(super) arena: f64,
    pub(super) roost: RoostPath,
    pub(super) configs: Vec<ControllerConfig>,
}

impl Scenario {
    /// Validate the arguments; `Err` is the one line to print.
    pub(super) fn from_args(args: &FlockArgs) -> Result<Self, String> {
        if args.robots < 2 {
            return Err(format!("--robots {}: need at least 2", args.robots));
        }
        if !(args.duration.is_finite() && args.duration > 0.0) {
            return Err(format!("--duration {}: must be > 0", args.duration));
        }
        if !(args.window.is_finite() && args.window > 0.0) {
            return Err(format!("--window {}: must be > 0", args.window));
        }
        if args.dims != 2 && args.dims != 3 {
            return Err(format!("--dims {}: must be 2 or 3", args.dims));
        }
        let Some(m) = per_axis(args.labels, args.dims) else {
            return Err(format!(
                "--labels {}: must be m^{} for an odd m ≥ 3",
                args.labels, args.dims
            ));
        };
        let arena = args
            .arena
            .unwrap_or(20.0 * (args.robots as f64 / 10.0).sqrt().max(1.0));
        if !(arena.is_finite() && arena > 0.0) {
            return Err(format!("--arena {arena}: must be > 0"));
        }
        let mut base = ControllerConfig {
            k: args.k,
            dims: args.dims,
            params: parse_params(&args.params)?,
            ..ControllerConfig::default()
        };
        base.params.d_u = Some(2.0 / (m - 1) as f64);
        let configs = args
            .controllers
            .split(',')
            .map(|spec| parse_controller(spec, &base))
            .collect::<Result<Vec<_>, _>>()?;
        for c in &configs {
            c.validate(args.robots).map_err(|e| e.to_string())?;
        }
        Ok(Self {
            robots: args.robots,
            dims: args.dims,
            k: args.k,
            seed: args.seed,
            duration: args.duration,
            window: args.window,
            substeps: args.substeps,
            arena,
            roost: parse_roost(args)?,
            configs,
        })
    }

    /// Build every controller.
    pub(super) fn controllers(&self) -> Result<Vec<Box<dyn Controller>>, String> {
        self.configs
            .iter()
            .map(|c| build_controller(c, self.robots).map_err(|e| e.to_string()))
            .collect()
    }
}

/// One tick: (time s, metrics, planning ms, mean sweeps, mean final KL).
type Sample = (f64, SwarmMetrics, f64, f64, f64);

pub(super) struct RunResult {
    name: String,
    samples: Vec<Sample>,
    /// Every robot's nearest-neighbour distance at each sample (for percentiles).
    nearest: Vec<Vec<f64>>,
    frames: Vec<SnapshotFrame>,
    collision_substeps: usize,
    minimum_separation: f64,
    minimum_separation_after_5s: f64,
}

/// From when the run's separation counts toward `minimum_separation_after_5s` (s).
const SEPARATION_FROM_S: f64 = 5.0;

/// Fly one controller over the scenario (snapshots only when `frames`).
pub(super) fn fly(
    mut controller: Box<dyn Controller>,
    scenario: &Scenario,
    frames: bool,
    progress: &ProgressBar,
) -> Result<RunResult, Box<dyn std::error::Error + Send + Sync>> {
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
    let start = initial_states(
        scenario.robots,
        scenario.dims,
        scenario.arena,
        0.5,
        &mut rng,
    )?;
    let mut swarm = PointMassSwarm::new(start, scenario.substeps);
    let period = controller.planning_period_s();
    let periods = usize::try_from(crate::model::saturating_count(scenario.duration / period))
        .unwrap_or(usize::MAX);
    let snapshot_times = [0.0, 10.0, 20.0, 30.0, 40.0];
    let trail_len =
        usize::try_from(crate::model::saturating_count(5.0 / period)).unwrap_or(usize::MAX);
    let mut history: Vec<Vec<Vec3>> = vec![Vec::new(); scenario.robots];
    let mut result = RunResult {
        name: controller.name(),
        samples: Vec::new(),
        nearest: Vec::new(),
        frames: Vec::new(),
        collision_substeps: 0,
        minimum_separation: f64::INFINITY,
        minimum_separation_after_5s: f64::INFINITY,
    };
    for tick in 0..periods {
        let t = tick as f64 * period;
        controller.set_roost(scenario.roost.at(t));
        let begin = Instant::now();
        let plan = controller.plan(&swarm.robots, &mut rng);
        let ms = begin.elapsed().as_secs_f64() * 1e3;
        if frames {
            for (h, r) in history.iter_mut().zip(&swarm.robots) {
                h.push(r.position);
                if h.len() > trail_len + 1 {
                    h.remove(0);
                }
            }
            if snapshot_times.iter().any(|s| (t - s).abs() < period / 2.0) {
                result.frames.push(SnapshotFrame {
                    time_s: t,
                    positions: swarm.positions(),
                    velocities: swarm.velocities(),
                    accelerations: plan.robots.iter().map(|p| p.acceleration).collect(),
                    trails: history.clone(),
                });
            }
        }
        let diags: Vec<_> = plan
            .robots
            .iter()
            .filter_map(|p| p.diagnostics.as_ref())
            .collect();
        let n = diags.len() as f64;
        let sweeps = diags
            .iter()
            .map(|d| d.sweeps as f64)
            .fold(0.0, |a, b| a + b)
            / n;
        let kl = diags.iter().map(|d| d.final_kl).fold(0.0, |a, b| a + b) / n;
        let outcome = swarm.advance(&plan, period)?;
        result.collision_substeps += outcome.collision_substeps;
        result.minimum_separation = result.minimum_separation.min(outcome.minimum_separation);
        if t >= SEPARATION_FROM_S {
            result.minimum_separation_after_5s = result
                .minimum_separation_after_5s
                .min(outcome.minimum_separation);
        }
        let positions = swarm.positions();
        result.samples.push((
            t + period,
            SwarmMetrics::measure(&positions, &swarm.velocities(), scenario.k),
            ms,
            sweeps,
            kl,
        ));
        result.nearest.push(nearest_distances(&positions));
        progress.inc(1);
    }
    Ok(result)
}

/// The CSV of one run: one row per tick.
fn run_csv(run: &RunResult) -> String {
    let mut csv = String::from("time_s,average_distance,nearest_neighbour_spacing,minimum_separation,velocity_difference,neighbour_velocity_difference,order_parameter,moving_order_parameter,mean_speed,mean_centroid_distance,max_centroid_distance,collisions,near_misses,components,cohesion_components,planning_ms,mean_sweeps,mean_final_kl\n");
    for (t, m, ms, sw, kl) in &run.samples {
        let _ = writeln!(
            csv,
            "{t:.3},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{ms:.4},{},{}",
            m.average_distance,
            m.nearest_neighbour_spacing,
            m.minimum_separation,
            m.velocity_difference,
            m.neighbour_velocity_difference,
            m.order_parameter,
            blank_if_none(m.moving_order_parameter),
            m.mean_speed,
            m.mean_centroid_distance,
            m.max_centroid_distance,
            m.collisions,
            m.near_misses,
            m.components,
            m.cohesion_components,
            blank_if_nan(*sw),
            blank_if_nan(*kl),
        );
    }
    csv
}

/// Summarise a run over its last `window_s` seconds (the whole run when it is shorter;
/// the summary's `window.seconds` is the span actually covered).
pub(super) fn summarise(run: &RunResult, window_s: f64, csv: String) -> ControllerSummary {
    let last_t = run.samples.last().map(|s| s.0).unwrap_or(0.0);
    let first_t = run.samples.first().map(|s| s.0).unwrap_or(0.0);
    let tail_from = last_t - window_s;
    let in_window: Vec<usize> = (0..run.samples.len())
        .filter(|&i| run.samples[i].0 >= tail_from - 1e-9)
        .collect();
    let tail: Vec<&SwarmMetrics> = in_window.iter().map(|&i| &run.samples[i].1).collect();
    let n = tail.len().max(1) as f64;
    let mean = |f: &dyn Fn(&SwarmMetrics) -> f64| tail.iter().map(|m| f(m)).sum::<f64>() / n;
    let moving: Vec<f64> = tail
        .iter()
        .filter_map(|m| m.moving_order_parameter)
        .collect();
    let nearest: Vec<f64> = in_window
        .iter()
        .flat_map(|&i| run.nearest[i].iter().copied())
        .collect();
    let metrics: Vec<(f64, SwarmMetrics)> = run.samples.iter().map(|s| (s.0, s.1)).collect();
    ControllerSummary {
        controller: run.name.clone(),
        periods: run.samples.len(),
        collision_substeps: run.collision_substeps,
        minimum_separation: run.minimum_separation,
        minimum_separation_after_5s: run.minimum_separation_after_5s,
        convergence_time_s: convergence_time(&metrics),
        window: WindowSummary {
            seconds: window_s.min(last_t - first_t),
            average_distance: mean(&|m| m.average_distance),
            nearest_neighbour_spacing: mean(&|m| m.nearest_neighbour_spacing),
            velocity_difference: mean(&|m| m.velocity_difference),
            neighbour_velocity_difference: mean(&|m| m.neighbour_velocity_difference),
            order_parameter: mean(&|m| m.order_parameter),
            moving_order_parameter: (!moving.is_empty())
                .then(|| moving.iter().sum::<f64>() / moving.len() as f64),
            moving_fraction: moving.len() as f64 / n,
            mean_speed: mean(&|m| m.mean_speed),
            mean_centroid_distance: mean(&|m| m.mean_centroid_distance),
            max_centroid_distance: tail
                .iter()
                .map(|m| m.max_centroid_distance)
                .fold(0.0, f64::max),
            max_components: tail.iter().map(|m| m.components).max().unwrap_or(0),
            max_cohesion_components: tail
                .iter()
                .map(|m| m.cohesion_components)
                .max()
                .unwrap_or(0),
            minimum_separation: tail
                .iter()
                .map(|m| m.minimum_separation)
                .fold(f64::INFINITY, f64::min),
            separation_p01: quantile(&nearest, 0.01),
        },
        mean_planning_ms: run.samples.iter().map(|s| s.2).sum::<f64>()
            / run.samples.len().max(1) as f64,
        csv,
    }
}

/// A progress bar over the planning periods of `controllers` flying `duration_s` each
/// (hidden when not on a terminal).
pub(super) fn progress_bar(controllers: &[Box<dyn Controller>], duration_s: f64) -> ProgressBar {
    let periods: u64 = controllers
        .iter()
        .map(|c| crate::model::saturating_count(duration_s / c.planning_period_s()))
        .sum();
    let progress = ProgressBar::new(periods);
    progress.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} periods ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress
}

/// How the roost moves, for the summary.
fn describe_roost(path: &RoostPath) -> String {
    match path {
        RoostPath::Fixed(c) => format!("fixed at [{}, {}, {}]", c.x, c.y, c.z),
        RoostPath::Migration { velocity: v, .. } => {
            format!("migrating at [{}, {}, {}] m/s", v.x, v.y, v.z)
        }
        RoostPath::Waypoints {
            points,
            speed_m_s,
            cyclic,
        } => format!(
            "{} waypoints at {speed_m_s} m/s{}",
            points.len(),
            if *cyclic { ", cyclic" } else { "" }
        ),
    }
}

pub fn run(args: FlockArgs) -> CliResult {
    if args.suite {
        return super::flock_suite::run(&args);
    }
    let scenario = match Scenario::from_args(&args) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        return fail(format!("{}: cannot create: {e}", args.out.display()));
    }
    let controllers = match scenario.controllers() {
        Ok(c) => c,
        Err(e) => return fail(e),
    };
    let progress = progress_bar(&controllers, args.duration);
    let mut runs = Vec::new();
    for ctl in controllers {
        runs.push(fly(ctl, &scenario, true, &progress)?);
    }
    progress.finish_and_clear();

    let files: Vec<String> = runs
        .iter()
        .map(|run| format!("metrics_{}.csv", run.name.replace('/', "_")))
        .collect();
    if let Err(e) = remove_stale_metrics(&args.out, &files) {
        return fail(e);
    }
    let mut summaries = Vec::new();
    for (run, file) in runs.iter().zip(files) {
        if let Err(e) = write(&args.out.join(&file), &run_csv(run)) {
            return fail(e);
        }
        summaries.push(summarise(run, args.window, file));
    }

    let mut pictures = Vec::new();
    if let Some(first) = runs.first() {
        let view = first
            .frames
            .iter()
            .map(|f| {
                let n = f.positions.len().max(1) as f64;
                let c: Vec3 = f.positions.iter().sum::<Vec3>() / n;
                f.positions
                    .iter()
                    .map(|p| (p - c).abs().max())
                    .fold(0.0, f64::max)
            })
            .fold(2.0, f64::max)
            * 2.4;
        let svg = snapshots_svg(&first.frames, view)?;
        write(&args.out.join("snapshots.svg"), &svg).map_err(|e| e.to_string())?;
        png(
            &args.out.join("snapshots.png"),
            snapshots_size(first.frames.len()),
            |a| draw_snapshots(a, &first.frames, view),
        )?;
        pictures.push("snapshots.svg".to_string());
        pictures.push("snapshots.png".to_string());
    }
    let series = |f: &dyn Fn(&SwarmMetrics) -> f64| -> Vec<Series> {
        runs.iter()
            .map(|r| Series {
                name: r.name.clone(),
                points: r.samples.iter().map(|s| (s.0, f(&s.1))).collect(),
            })
            .collect()
    };
    let distance = series(&|m| m.average_distance);
    let velocity = series(&|m| m.velocity_difference);
    let svg = time_series_svg(&distance, &velocity)?;
    write(&args.out.join("distance_velocity.svg"), &svg).map_err(|e| e.to_string())?;
    png(
        &args.out.join("distance_velocity.png"),
        TIME_SERIES_SIZE,
        |a| draw_time_series(a, &distance, &velocity),
    )?;
    pictures.push("distance_velocity.svg".to_string());
    pictures.push("distance_velocity.png".to_string());

    if args.convergence {
        let preset = scenario
            .configs
            .iter()
            .find(|c| c.controller == ControllerKind::Mfa)
            .map(|c| c.preset)
            .unwrap_or(Preset::Flockd);
        let (kl, times) = convergence(&args, scenario.arena, preset)?;
        let svg = convergence_svg(&kl, &times)?;
        write(&args.out.join("convergence.svg"), &svg).map_err(|e| e.to_string())?;
        png(&args.out.join("convergence.png"), CONVERGENCE_SIZE, |a| {
            draw_convergence(a, &kl, &times)
        })?;
        pictures.push("convergence.svg".to_string());
        pictures.push("convergence.png".to_string());
    }

    let summary = Summary {
        robots: args.robots,
        dims: args.dims,
        arena_m: scenario.arena,
        k: args.k,
        labels: args.labels,
        seed: args.seed,
        duration_s: args.duration,
        roost: describe_roost(&scenario.roost),
        controllers: summaries,
        pictures,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    write(&args.out.join("summary.json"), &json).map_err(|e| e.to_string())?;
    println!("{json}");
    Ok(ExitCode::SUCCESS)
}

/// Draw a picture into a PNG file (the bitmap backend writes on `present`).
fn png(
    path: &std::path::Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), String> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw(&root).map_err(|e| format!("{}: {e}", path.display()))
}

/// Remove the `metrics_*.csv` files an earlier run left in `dir` that this run does not
/// write (other controllers), so the directory holds one run's results. Only files named as
/// flockd names them are touched.
fn remove_stale_metrics(dir: &std::path::Path, keep: &[String]) -> Result<(), String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("{}: cannot list: {e}", dir.display()))?;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let ours = name.starts_with("metrics_") && name.ends_with(".csv");
        if ours && !keep.contains(&name) && entry.path().is_file() {
            std::fs::remove_file(entry.path())
                .map_err(|e| format!("{}: cannot remove: {e}", entry.path().display()))?;
        }
    }
    Ok(())
}

fn write(path: &std::path::Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// Fig. 4a, b: fly the MFA swarm for each k and lattice size; mean KL of sweep s over all
/// solves (k series), and the mean one-neighbourhood solve time (tables included).
fn convergence(
    args: &FlockArgs,
    arena: f64,
    preset: Preset,
) -> Result<(Vec<Series>, Vec<Series>), Box<dyn std::error::Error + Send + Sync>> {
    let label_sizes: &[usize] = if args.dims == 2 {
        &[9, 25, 49, 81, 121]
    } else {
        &[27, 125]
    };
    let ks: Vec<usize> = [3usize, 5, 7]
        .into_iter()
        .filter(|&k| k < args.robots)
        .collect();
    let mut kl_series = Vec::new();
    let mut time_series = Vec::new();
    for &k in &ks {
        let mut times = Vec::new();
        for &labels in label_sizes {
            let Some(m) = per_axis(labels, args.dims) else {
                continue;
            };
            let mut cfg = ControllerConfig {
                preset,
                k,
                dims: args.dims,
                ..ControllerConfig::default()
            };
            cfg.params.u_max = Some(1.0);
            cfg.params.d_u = Some(2.0 / (m - 1) as f64);
            cfg.validate(args.robots)?;
            let mut ctl = MfaController::new(&cfg, PlannerPath::Optimised)?;
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
            let mut swarm = PointMassSwarm::new(
                initial_states(args.robots, args.dims, arena, 0.5, &mut rng)?,
                1,
            );
            let period = ctl.planning_period_s();
            let periods = ((args.duration.min(20.0)) / period).round().max(1.0) as usize;
            let mut kl_sum: Vec<f64> = Vec::new();
            let mut kl_count: Vec<usize> = Vec::new();
            let mut solve_ms = Vec::new();
            for _ in 0..periods {
                let plan = ctl.plan(&swarm.robots, &mut rng);
                for root in 0..args.robots.min(20) {
                    let t0 = Instant::now();
                    std::hint::black_box(ctl.plan_roots(&swarm.robots, &[root]));
                    solve_ms.push(t0.elapsed().as_secs_f64() * 1e3);
                }
                if labels == 25 || (args.dims == 3 && labels == 125) {
                    for d in plan.robots.iter().filter_map(|p| p.diagnostics.as_ref()) {
                        for (s, kl) in d.kl_per_sweep.iter().enumerate() {
                            if kl_sum.len() <= s {
                                kl_sum.push(0.0);
                                kl_count.push(0);
                            }
                            kl_sum[s] += kl;
                            kl_count[s] += 1;
                        }
                    }
                }
                swarm.advance(&plan, period)?;
            }
            if !kl_sum.is_empty() {
                kl_series.push(Series {
                    name: format!("k = {k} ({labels} labels)"),
                    points: kl_sum
                        .iter()
                        .zip(&kl_count)
                        .enumerate()
                        .map(|(s, (sum, c))| ((s + 1) as f64, sum / *c as f64))
                        .collect(),
                });
            }
            times.push((
                labels as f64,
                solve_ms.iter().sum::<f64>() / solve_ms.len().max(1) as f64,
            ));
        }
        time_series.push(Series {
            name: format!("k = {k}"),
            points: times,
        });
    }
    Ok((kl_series, time_series))
}

//! `flockd bench <what>`: benchmarks that print JSON numbers.
//!
//! `flockd bench plan --robots N --k K --labels M --dims 2|3 [--preset P] [--seed S]
//! [--periods R]` plans a moving point-mass swarm for R periods (after one warm-up period)
//! and prints the median and p99 whole-swarm planning time (rayon on every core) and the
//! median and p99 time of one neighbourhood solve (single root, its pair tables included,
//! measured on up to 200 roots of each period's state, after all the whole-swarm
//! periods). `whole_swarm_cpu_ms` is the process CPU time of a period (all threads), which
//! other load on the machine does not inflate.
//! The swarm starts uniformly at the paper's density (side 20·√(N/10) m in 2D,
//! 20·∛(N/10) m in 3D, at least 10 m) with random velocities up to 0.7 m/s per axis and
//! flies its own plans between periods.
//! M must be m^dims for an odd m ≥ 3 (9, 25, 49, 81, 121 in 2D; 27, 125 in 3D); the
//! lattice keeps u_max = 1 and uses d_u = 2/(m − 1).
//!
//! `bench` is a subcommand enum so that other benches (`bench radio`, `bench sim`) slot in.

use std::process::ExitCode;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::CliResult;
use crate::config::ranges::{self, count_flag};
use crate::flocking::pointmass::PointMassSwarm;
use crate::flocking::{
    Controller, ControllerConfig, MfaController, PlannerPath, Preset, RobotInput,
};
use crate::model::Vec3;

/// Examples under `flockd bench --help`.
pub const EXAMPLES: &str = "\
Examples:
  flockd bench plan --robots 1000 --k 7 --labels 125 --dims 3
  flockd bench plan --robots 100 --preset released --periods 20";

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum BenchCommand {
    /// Whole-swarm and per-neighbourhood MFA planning time.
    Plan(BenchPlanArgs),
}

#[derive(Debug, clap::Args)]
pub struct BenchPlanArgs {
    /// Robots in the planned swarm (random positions at the paper's density).
    #[arg(long, default_value_t = 100, value_parser = count_flag(&ranges::BENCH_ROBOTS))]
    pub robots: usize,
    /// Neighbours per robot (the neighbourhood MRF has k + 1 nodes).
    #[arg(long, default_value_t = 7, value_parser = count_flag(&ranges::BENCH_K))]
    pub k: usize,
    /// Control lattice size m^dims (9, 25, 49, 81, 121 in 2D; 27, 125 in 3D).
    #[arg(long, default_value_t = 25, value_parser = count_flag(&ranges::BENCH_LABELS))]
    pub labels: usize,
    /// Planar (2) or spatial (3) flocking.
    #[arg(long, default_value_t = 2, value_parser = count_flag(&ranges::BENCH_DIMS))]
    pub dims: usize,
    /// MFA preset whose parameters are timed.
    #[arg(long, value_enum, default_value_t = PresetArg::Flockd)]
    pub preset: PresetArg,
    /// Seed of the random swarm.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Timed periods.
    #[arg(long, default_value_t = 10, value_parser = count_flag(&ranges::BENCH_PERIODS))]
    pub periods: usize,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PresetArg {
    Released,
    Paper,
    Flockd,
}

impl From<PresetArg> for Preset {
    fn from(p: PresetArg) -> Self {
        match p {
            PresetArg::Released => Preset::Released,
            PresetArg::Paper => Preset::Paper,
            PresetArg::Flockd => Preset::Flockd,
        }
    }
}

#[derive(Debug, Serialize)]
struct Stats {
    median: f64,
    p99: f64,
    mean: f64,
    samples: usize,
}

impl Stats {
    fn of(mut xs: Vec<f64>) -> Self {
        xs.sort_by(f64::total_cmp);
        let n = xs.len();
        let at = |q: f64| {
            if n == 0 {
                0.0
            } else {
                xs[((q * (n - 1) as f64).round() as usize).min(n - 1)]
            }
        };
        Self {
            median: at(0.5),
            p99: at(0.99),
            mean: if n == 0 {
                0.0
            } else {
                xs.iter().sum::<f64>() / n as f64
            },
            samples: n,
        }
    }
}

#[derive(Debug, Serialize)]
struct BenchPlanOut {
    robots: usize,
    k: usize,
    labels: usize,
    dims: usize,
    preset: String,
    seed: u64,
    periods: usize,
    threads: usize,
    whole_swarm_ms: Stats,
    /// Process CPU time of one whole-swarm period (all threads): robust to other load.
    whole_swarm_cpu_ms: Stats,
    per_neighbourhood_ms: Stats,
    mean_sweeps: f64,
}

/// Labels per axis m with m^dims = labels, if any.
fn per_axis(labels: usize, dims: usize) -> Option<usize> {
    (3..=64)
        .step_by(2)
        .find(|m: &usize| m.checked_pow(dims as u32) == Some(labels))
}

/// CPU time consumed by this process so far (all threads), ms.
fn process_cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec into the valid pointer it is given.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return f64::NAN;
    }
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 / 1e6
}

fn fail(message: String) -> CliResult {
    eprintln!("flockd bench plan: {message}");
    Ok(ExitCode::from(2))
}

pub fn run(args: BenchArgs) -> CliResult {
    match args.what {
        BenchCommand::Plan(a) => run_plan(a),
    }
}

fn run_plan(a: BenchPlanArgs) -> CliResult {
    if a.dims != 2 && a.dims != 3 {
        return fail(format!("--dims {}: must be 2 or 3", a.dims));
    }
    let Some(m) = per_axis(a.labels, a.dims) else {
        return fail(format!(
            "--labels {}: must be m^{} for an odd m ≥ 3 (e.g. {})",
            a.labels,
            a.dims,
            if a.dims == 2 {
                "9, 25, 49, 81, 121"
            } else {
                "27, 125, 343"
            }
        ));
    };
    let mut config = ControllerConfig {
        preset: a.preset.into(),
        k: a.k,
        dims: a.dims,
        ..ControllerConfig::default()
    };
    config.params.u_max = Some(1.0);
    config.params.d_u = Some(2.0 / (m - 1) as f64);
    if let Err(e) = config.validate(a.robots) {
        return fail(e.to_string());
    }
    let mut controller = MfaController::new(&config, PlannerPath::Optimised)?;
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let scale = a.robots as f64 / 10.0;
    let side = if a.dims == 2 {
        20.0 * scale.sqrt()
    } else {
        20.0 * scale.cbrt()
    }
    .max(10.0);
    let robots: Vec<RobotInput> = (0..a.robots)
        .map(|_| {
            let h = side / 2.0;
            let z = if a.dims == 3 {
                rng.gen_range(-h..h)
            } else {
                0.0
            };
            let vz = if a.dims == 3 {
                rng.gen_range(-0.7..0.7)
            } else {
                0.0
            };
            RobotInput::active(
                Vec3::new(rng.gen_range(-h..h), rng.gen_range(-h..h), z),
                Vec3::new(rng.gen_range(-0.7..0.7), rng.gen_range(-0.7..0.7), vz),
            )
        })
        .collect();
    let mut swarm = PointMassSwarm::new(robots, 1);
    let period = controller.planning_period_s();
    let mut whole = Vec::new();
    let mut whole_cpu = Vec::new();
    let mut single = Vec::new();
    let mut sweeps = Vec::new();
    let mut states = Vec::new();
    for tick in 0..=a.periods {
        let cpu_start = process_cpu_ms();
        let start = Instant::now();
        let plan = controller.plan(&swarm.robots, &mut rng);
        let elapsed = start.elapsed().as_secs_f64() * 1e3;
        let cpu = process_cpu_ms() - cpu_start;
        if tick > 0 {
            whole.push(elapsed);
            whole_cpu.push(cpu);
            states.push(swarm.robots.clone());
            sweeps.extend(
                plan.robots
                    .iter()
                    .filter_map(|p| p.diagnostics.as_ref())
                    .map(|d| d.sweeps as f64),
            );
        }
        swarm.advance(&plan, period)?;
    }
    // Single neighbourhoods after the whole-swarm periods, on the same states, so that
    // neither measurement disturbs the other's caches.
    let stride = (a.robots / 200).max(1);
    for robots in &states {
        for root in (0..a.robots).step_by(stride) {
            let start = Instant::now();
            let one = controller.plan_roots(robots, &[root]);
            single.push(start.elapsed().as_secs_f64() * 1e3);
            std::hint::black_box(one);
        }
    }
    let out = BenchPlanOut {
        robots: a.robots,
        k: a.k,
        labels: a.labels,
        dims: a.dims,
        preset: format!("{:?}", config.preset).to_lowercase(),
        seed: a.seed,
        periods: a.periods,
        threads: rayon::current_num_threads(),
        whole_swarm_ms: Stats::of(whole),
        whole_swarm_cpu_ms: Stats::of(whole_cpu),
        per_neighbourhood_ms: Stats::of(single),
        mean_sweeps: sweeps.iter().sum::<f64>() / sweeps.len().max(1) as f64,
    };
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}

//! `flockd plan --scene FILE.json`: solve one planning period for a given swarm and print the
//! plans as JSON (the format below is a stable interface: scripts and tests parse it).
//!
//! Input: `{"preset": "released"|"paper"|"flockd", "params": {...overrides...}, "k": 3,
//! "robots": [{"position": [x,y,z], "velocity": [vx,vy,vz]}, ...]}`; optional keys
//! `"controller"` (default `mfa`), `"dims"` (default 2) and per robot `"status"`
//! (`"active"` | `"obstacle"`). Output: `{"robots": [{"root": i, "acceleration": [..],
//! "label_index": n, "neighbors": [i, j1, ...], "sweeps": s, "node_updates": u,
//! "final_kl": x}, ...], "timing_ms": t}` — the executed acceleration, the label index in
//! lattice order (x outer, then y, then z), neighbours root first; baselines and obstacles
//! print `null` for the MFA-only fields. Bad input prints one line naming the file and what
//! was wrong (with JSON line/column) and exits with status 2.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::CliResult;
use crate::flocking::{
    build_controller, ControllerConfig, ControllerKind, ParamOverrides, Preset, RobotInput,
    RobotStatus,
};
use crate::model::Vec3;

#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Scene JSON file.
    #[arg(long)]
    pub scene: PathBuf,
    /// Seed of the RNG handed to the controller (only Vicsek draws from it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneRobot {
    position: [f64; 3],
    velocity: [f64; 3],
    #[serde(default)]
    status: RobotStatus,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Scene {
    #[serde(default)]
    controller: ControllerKind,
    #[serde(default)]
    preset: Preset,
    #[serde(default)]
    params: ParamOverrides,
    #[serde(default = "default_k")]
    k: usize,
    #[serde(default = "default_dims")]
    dims: usize,
    robots: Vec<SceneRobot>,
}

fn default_k() -> usize {
    3
}

fn default_dims() -> usize {
    2
}

#[derive(Debug, Serialize)]
struct RobotOut {
    root: usize,
    acceleration: [f64; 3],
    label_index: Option<usize>,
    neighbors: Vec<usize>,
    sweeps: Option<usize>,
    node_updates: Option<usize>,
    final_kl: Option<f64>,
}

#[derive(Debug, Serialize)]
struct PlanOut {
    robots: Vec<RobotOut>,
    timing_ms: f64,
}

fn fail(message: String) -> CliResult {
    eprintln!("flockd plan: {message}");
    Ok(ExitCode::from(2))
}

pub fn run(args: PlanArgs) -> CliResult {
    let file = args.scene.display().to_string();
    let text = match std::fs::read_to_string(&args.scene) {
        Ok(t) => t,
        Err(e) => return fail(format!("{file}: cannot read: {e}")),
    };
    let scene: Scene = match serde_json::from_str(&text) {
        Ok(s) => s,
        Err(e) => return fail(format!("{file}: {e}")),
    };
    for (i, r) in scene.robots.iter().enumerate() {
        if r.position.iter().chain(&r.velocity).any(|x| !x.is_finite()) {
            return fail(format!(
                "{file}: robots[{i}]: position and velocity must be finite"
            ));
        }
    }
    let config = ControllerConfig {
        controller: scene.controller,
        preset: scene.preset,
        k: scene.k,
        dims: scene.dims,
        params: scene.params,
        ..ControllerConfig::default()
    };
    let mut controller = match build_controller(&config, scene.robots.len()) {
        Ok(c) => c,
        Err(e) => return fail(format!("{file}: {e}")),
    };
    let robots: Vec<RobotInput> = scene
        .robots
        .iter()
        .map(|r| RobotInput {
            position: Vec3::from(r.position),
            velocity: Vec3::from(r.velocity),
            status: r.status,
        })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed);
    let start = Instant::now();
    let plan = controller.plan(&robots, &mut rng);
    let timing_ms = start.elapsed().as_secs_f64() * 1e3;
    let out = PlanOut {
        robots: plan
            .robots
            .into_iter()
            .enumerate()
            .map(|(root, p)| RobotOut {
                root,
                acceleration: [p.acceleration.x, p.acceleration.y, p.acceleration.z],
                label_index: p.label_index,
                neighbors: p.neighbors,
                sweeps: p.diagnostics.as_ref().map(|d| d.sweeps),
                node_updates: p.diagnostics.as_ref().map(|d| d.node_updates),
                final_kl: p.diagnostics.as_ref().map(|d| d.final_kl),
            })
            .collect(),
        timing_ms,
    };
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(ExitCode::SUCCESS)
}

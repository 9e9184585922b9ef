//! `flockd flock --suite`: the flocking benchmark grid. Every controller of `--controllers`
//! flies every cell {`--suite-robots`} × {2D, 3D} × seeds 0..`--suite-seeds` from a random
//! start at rest at the paper's density (arena 20·√(N/10) m unless `--arena`), with the
//! roost of `--migrate` / `--waypoints` (fixed at the origin without either), for
//! `--suite-durations` (one per size; `--duration` without it) seconds; 2D cells use k = 5 and 25 labels, 3D cells k = 7 and 125 labels.
//!
//! Outputs in `--out`: `suite.json` (every run's summary, as in `summary.json`) and
//! `suite.md`: one row per (N, dims, controller) with the worst case over the seeds for
//! cohesion and separation (max k-NN and cohesion components, max centroid distance, min
//! d_min from 5 s on, min 1st
//! percentile of nearest-neighbour distances), the mean over seeds for D̄, d_nn, D_v^nb and
//! order (order while moving when the roost moves), and the latest convergence time; then
//! the `mfa/flockd` targets checked cell by cell (one component; d_min ≥ 0.8 m; D_v^nb and
//! D̄ at or below `mfa/released` and `olfati_saber` when those ran; order while moving ≥ 0.9
//! when the roost moves), each miss named.

use std::fmt::Write as _;

use serde::Serialize;

use super::flock::{fail, fly, progress_bar, summarise, ControllerSummary, FlockArgs, Scenario};
use super::CliResult;

/// One suite cell's runs.
#[derive(Debug, Serialize)]
struct Cell {
    robots: usize,
    dims: usize,
    k: usize,
    labels: usize,
    seed: u64,
    arena_m: f64,
    controllers: Vec<ControllerSummary>,
}

#[derive(Debug, Serialize)]
struct SuiteReport {
    /// Seconds per swarm size.
    durations_s: Vec<(usize, f64)>,
    window_s: f64,
    roost_moves: bool,
    cells: Vec<Cell>,
}

/// Per (N, dims, controller): aggregates over seeds.
struct Row {
    robots: usize,
    dims: usize,
    controller: String,
    max_components: usize,
    max_cohesion_components: usize,
    max_centroid_distance: f64,
    minimum_separation: f64,
    separation_p01: f64,
    average_distance: f64,
    nearest_neighbour_spacing: f64,
    neighbour_velocity_difference: f64,
    order: Option<f64>,
    convergence_time_s: Option<f64>,
    collision_substeps: usize,
}

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n.max(1) as f64
}

fn rows(cells: &[Cell], moving: bool) -> Vec<Row> {
    let mut out: Vec<Row> = Vec::new();
    let mut keys: Vec<(usize, usize, String)> = Vec::new();
    for c in cells {
        for s in &c.controllers {
            let key = (c.robots, c.dims, s.controller.clone());
            if !keys.contains(&key) {
                keys.push(key);
            }
        }
    }
    for (robots, dims, controller) in keys {
        let runs: Vec<&ControllerSummary> = cells
            .iter()
            .filter(|c| c.robots == robots && c.dims == dims)
            .flat_map(|c| c.controllers.iter())
            .filter(|s| s.controller == controller)
            .collect();
        let w = |f: &dyn Fn(&ControllerSummary) -> f64| mean(runs.iter().map(|s| f(s)));
        let order = if moving {
            let all: Option<Vec<f64>> = runs
                .iter()
                .map(|s| s.window.moving_order_parameter)
                .collect();
            all.map(|v| mean(v.into_iter()))
        } else {
            Some(w(&|s| s.window.order_parameter))
        };
        let times: Option<Vec<f64>> = runs.iter().map(|s| s.convergence_time_s).collect();
        out.push(Row {
            robots,
            dims,
            controller,
            max_components: runs
                .iter()
                .map(|s| s.window.max_components)
                .max()
                .unwrap_or(0),
            max_cohesion_components: runs
                .iter()
                .map(|s| s.window.max_cohesion_components)
                .max()
                .unwrap_or(0),
            max_centroid_distance: runs
                .iter()
                .map(|s| s.window.max_centroid_distance)
                .fold(0.0, f64::max),
            minimum_separation: runs
                .iter()
                .map(|s| s.minimum_separation_after_5s)
                .fold(f64::INFINITY, f64::min),
            separation_p01: runs
                .iter()
                .map(|s| s.window.separation_p01)
                .fold(f64::INFINITY, f64::min),
            average_distance: w(&|s| s.window.average_distance),
            nearest_neighbour_spacing: w(&|s| s.window.nearest_neighbour_spacing),
            neighbour_velocity_difference: w(&|s| s.window.neighbour_velocity_difference),
            order,
            convergence_time_s: times.map(|t| t.into_iter().fold(0.0, f64::max)),
            collision_substeps: runs.iter().map(|s| s.collision_substeps).sum(),
        });
    }
    out
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map(|v| format!("{v:.digits$}"))
        .unwrap_or_else(|| "—".into())
}

/// The `mfa/flockd` target misses of one (N, dims) cell.
fn misses(rows: &[Row], robots: usize, dims: usize, moving: bool) -> Vec<String> {
    let cell: Vec<&Row> = rows
        .iter()
        .filter(|r| r.robots == robots && r.dims == dims)
        .collect();
    let Some(f) = cell.iter().find(|r| r.controller == "mfa/flockd") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    if f.max_components != 1 || f.max_cohesion_components != 1 {
        out.push(format!(
            "{} k-NN / {} cohesion components",
            f.max_components, f.max_cohesion_components
        ));
    }
    if f.minimum_separation < 0.8 {
        out.push(format!("d_min {:.2} m < 0.8 m", f.minimum_separation));
    }
    for other in ["mfa/released", "olfati_saber"] {
        if let Some(o) = cell.iter().find(|r| r.controller == other) {
            if f.neighbour_velocity_difference > o.neighbour_velocity_difference {
                out.push(format!(
                    "D_v^nb {:.3} > {other} {:.3}",
                    f.neighbour_velocity_difference, o.neighbour_velocity_difference
                ));
            }
            if f.average_distance > o.average_distance {
                out.push(format!(
                    "D̄ {:.2} > {other} {:.2}",
                    f.average_distance, o.average_distance
                ));
            }
        }
    }
    if moving {
        match f.order {
            Some(o) if o >= 0.9 => {}
            Some(o) => out.push(format!("order while moving {o:.3} < 0.9")),
            None => out.push("not moving in some seed's window".into()),
        }
    }
    out
}

fn markdown(report: &SuiteReport, rows: &[Row], command: &str) -> String {
    let moving = report.roost_moves;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Flocking suite\n\n`{command}`\n\nRun length (N, s): {:?}, window {} s, roost {}. Worst case over \
         seeds: comp (max k-NN components / max cohesion components, pairs < 2.5 m linked), R_max (max distance to the centroid), d_min (from 5 s on: the start is only ≥ 0.5 m apart), p01 (1st \
         percentile of nearest-neighbour distances); mean over seeds: D̄, d_nn, D_v^nb, {}; \
         t_conv: latest time from which one component and D_v^nb ≤ 0.1 m/s hold (— if some \
         seed never settles).\n",
        report.durations_s,
        report.window_s,
        if moving { "moving" } else { "fixed" },
        if moving {
            "order while moving (— if some seed is not moving)"
        } else {
            "order"
        }
    );
    md.push_str("| N | dims | controller | comp | R_max m | d_min m | p01 m | D̄ m | d_nn m | D_v^nb m/s | order | t_conv s | collisions |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {}D | {} | {} / {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {} | {} | {} |",
            r.robots,
            r.dims,
            r.controller,
            r.max_components,
            r.max_cohesion_components,
            r.max_centroid_distance,
            r.minimum_separation,
            r.separation_p01,
            r.average_distance,
            r.nearest_neighbour_spacing,
            r.neighbour_velocity_difference,
            opt(r.order, 3),
            opt(r.convergence_time_s, 1),
            r.collision_substeps,
        );
    }
    let mut cells: Vec<(usize, usize)> = rows.iter().map(|r| (r.robots, r.dims)).collect();
    cells.dedup();
    md.push_str("\n## `mfa/flockd` targets\n\n");
    for (n, d) in cells {
        let m = misses(rows, n, d, moving);
        let _ = writeln!(
            md,
            "- N = {n}, {d}D: {}",
            if m.is_empty() {
                "all met".to_string()
            } else {
                m.join("; ")
            }
        );
    }
    md
}

pub fn run(args: &FlockArgs) -> CliResult {
    let robots: Result<Vec<usize>, _> = args
        .suite_robots
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect();
    let robots = match robots {
        Ok(r) if !r.is_empty() && r.iter().all(|&n| n >= 2) => r,
        _ => {
            return fail(format!(
                "--suite-robots {}: expected comma-separated swarm sizes ≥ 2",
                args.suite_robots
            ))
        }
    };
    let durations: Vec<f64> = match &args.suite_durations {
        None => vec![args.duration; robots.len()],
        Some(text) => {
            let d: Result<Vec<f64>, _> = text.split(',').map(|x| x.trim().parse::<f64>()).collect();
            match d {
                Ok(d) if d.len() == robots.len() && d.iter().all(|s| s.is_finite() && *s > 0.0) => d,
                _ => {
                    return fail(format!(
                        "--suite-durations {text}: expected {} durations > 0 (one per --suite-robots entry)",
                        robots.len()
                    ))
                }
            }
        }
    };
    if args.suite_seeds == 0 {
        return fail("--suite-seeds 0: need at least one seed".into());
    }
    let mut grid = Vec::new();
    for (&n, &duration) in robots.iter().zip(&durations) {
        for (dims, k, labels) in [(2, 5, 25), (3, 7, 125)] {
            for seed in 0..args.suite_seeds {
                let cell_args = FlockArgs {
                    robots: n,
                    dims,
                    k: k.min(n - 1),
                    labels,
                    seed,
                    duration,
                    ..args.clone()
                };
                match Scenario::from_args(&cell_args) {
                    Ok(s) => grid.push(s),
                    Err(e) => return fail(e),
                }
            }
        }
    }
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        return fail(format!("{}: cannot create: {e}", args.out.display()));
    }
    let mut cells = Vec::new();
    let mut roost_moves = false;
    for scenario in &grid {
        roost_moves |= scenario.roost.moves();
        let controllers = match scenario.controllers() {
            Ok(c) => c,
            Err(e) => return fail(e),
        };
        let progress = progress_bar(&controllers, scenario.duration);
        let mut summaries = Vec::new();
        for ctl in controllers {
            let run = fly(ctl, scenario, false, &progress)?;
            summaries.push(summarise(&run, scenario.window, String::new()));
        }
        progress.finish_and_clear();
        eprintln!(
            "suite: N = {}, {}D, seed {} done",
            scenario.robots, scenario.dims, scenario.seed
        );
        cells.push(Cell {
            robots: scenario.robots,
            dims: scenario.dims,
            k: scenario.k,
            labels: if scenario.dims == 2 { 25 } else { 125 },
            seed: scenario.seed,
            arena_m: scenario.arena,
            controllers: summaries,
        });
    }
    let report = SuiteReport {
        durations_s: robots
            .iter()
            .copied()
            .zip(durations.iter().copied())
            .collect(),
        window_s: args.window,
        roost_moves,
        cells,
    };
    let table = rows(&report.cells, roost_moves);
    let command: Vec<String> = std::env::args().collect();
    let md = markdown(&report, &table, &command.join(" "));
    let json = serde_json::to_string_pretty(&report)?;
    for (name, text) in [("suite.json", json.as_str()), ("suite.md", md.as_str())] {
        let path = args.out.join(name);
        if let Err(e) = std::fs::write(&path, text) {
            return fail(format!("{}: cannot write: {e}", path.display()));
        }
    }
    print!("{md}");
    Ok(std::process::ExitCode::SUCCESS)
}

//! `flockd mocap CONFIG`: check the mocap before flying.
//!
//! Opens the source the config's `[mocap]` table describes (the same `open_source` `fly`
//! uses) and shows, per body, the accepted rate, drops by reason (untracked, NaN, bad
//! quaternion, jump, stale/out-of-order), the last position in world metres and the latency
//! estimate; plus the connection state. A full flockd config and a file with just `[mocap]`
//! both work: the `[mocap]` table is read on its own, and when the file is also a valid
//! flockd config its drones' mocap names are the bodies required (listed even when never
//! seen). Otherwise the required bodies are the `[[mocap.bodies]]` names, if any.
//!
//! Ends: `--once` prints one view as soon as every required body (or, with none required,
//! any body) has been seen, or after `--duration` (default 5 s), and exits 0 only if every
//! required body was seen; `--duration S` runs S seconds, refreshing every `--interval`, and
//! exits 0 if any sample was accepted; neither: runs until Ctrl-C.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use serde::Deserialize;

use super::CliResult;
use crate::config::ranges::{self, float_flag};
use crate::config::{check_mocap_ranges, FlockdConfig};
use crate::mocap::config::MocapConfig;
use crate::mocap::{open_source, BodyStatistics, SourceStatistics};

#[derive(Debug, clap::Args)]
pub struct MocapArgs {
    /// flockd config file; its `[mocap]` table is used.
    pub config: PathBuf,
    /// Print one view once every mapped body has been seen (or at --duration), then exit.
    #[arg(long)]
    pub once: bool,
    /// Stop after this many seconds.
    #[arg(long, value_parser = float_flag(&ranges::MOCAP_DURATION))]
    pub duration: Option<f64>,
    /// Refresh interval, seconds.
    #[arg(long, default_value_t = 1.0, value_parser = float_flag(&ranges::MOCAP_INTERVAL))]
    pub interval: f64,
    /// Print each view as one JSON line (statistics) instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Deserialize)]
struct MocapTable {
    mocap: MocapConfig,
}

/// The `[mocap]` table of a config text; errors carry toml's line/column.
pub fn mocap_config_from_toml(text: &str) -> Result<MocapConfig, String> {
    #[derive(Deserialize)]
    struct Outer {
        mocap: Option<toml::Value>,
    }
    let outer: Outer = toml::from_str(text).map_err(|e| e.to_string())?;
    let Some(value) = outer.mocap else {
        return Err("no [mocap] table".into());
    };
    // Re-parse just the table so errors point into `[mocap]` with its own key names.
    let mut wrapper = toml::Table::new();
    wrapper.insert("mocap".into(), value);
    let text = toml::to_string(&wrapper).map_err(|e| e.to_string())?;
    toml::from_str::<MocapTable>(&text)
        .map(|t| t.mocap)
        .map_err(|e| e.message().to_string().replace('\n', " "))
}

fn fmt_opt(v: Option<f64>, scale: f64, width: usize, precision: usize) -> String {
    match v {
        Some(v) => format!("{:>width$.precision$}", v * scale),
        None => format!("{:>width$}", "-"),
    }
}

/// The terminal view (pure).
pub fn render(source: &str, stats: &SourceStatistics, elapsed: Duration) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "{source}: {} after {:.1} s — {} frames, {} malformed, {} overflowed, {} unmapped samples, {} connects\n",
        if stats.connected { "connected" } else { "NOT connected" },
        elapsed.as_secs_f64(),
        stats.frames,
        stats.malformed,
        stats.overflowed,
        stats.unmapped_samples,
        stats.connects,
    ));
    if let Some(e) = &stats.last_error {
        out.push_str(&format!("last error: {e}\n"));
    }
    if stats.links.len() > 1 {
        for link in &stats.links {
            let state = if link.connected {
                "connected"
            } else {
                "NOT connected"
            };
            out.push_str(&format!(
                "  {}: {state}, {} connects{}\n",
                link.name,
                link.connects,
                link.last_error
                    .as_deref()
                    .map(|e| format!(" — {e}"))
                    .unwrap_or_default()
            ));
        }
    }
    out.push_str(&format!(
        "{:<16} {:>8} {:>9} {:>9} {:>5} {:>5} {:>5} {:>5} {:>6}  {:>26} {:>8}\n",
        "body",
        "rate Hz",
        "accepted",
        "untracked",
        "nan",
        "quat",
        "jump",
        "stale",
        "order",
        "last position (m)",
        "lat ms"
    ));
    for (name, b) in &stats.bodies {
        let position = match b.last_position {
            Some(p) => format!("({:>7.3},{:>7.3},{:>7.3})", p.x, p.y, p.z),
            None => "never seen".to_string(),
        };
        out.push_str(&format!(
            "{:<16} {} {:>9} {:>9} {:>5} {:>5} {:>5} {:>5} {:>6}  {:>26} {}\n",
            name,
            fmt_opt(b.rate_hz, 1.0, 8, 1),
            b.accepted,
            b.dropped.untracked,
            b.dropped.non_finite,
            b.dropped.bad_quaternion,
            b.dropped.jump,
            b.dropped.stale,
            b.dropped.out_of_order,
            position,
            fmt_opt(b.latency_s, 1000.0, 8, 1),
        ));
    }
    out
}

fn fail(message: String) -> CliResult {
    eprintln!("flockd mocap: {message}");
    Ok(ExitCode::from(2))
}

pub fn run(args: MocapArgs) -> CliResult {
    let file = args.config.display().to_string();
    let text = match std::fs::read_to_string(&args.config) {
        Ok(t) => t,
        Err(e) => return fail(format!("{file}: {e}")),
    };
    let config = match mocap_config_from_toml(&text) {
        Ok(c) => c,
        Err(e) => return fail(format!("{file}: [mocap]: {e}")),
    };
    if let Err(e) = check_mocap_ranges(&config) {
        return fail(e.located(&file, &text).to_string());
    }
    let duration = match args.duration {
        Some(d) => Some(crate::model::saturating_secs(d)),
        None if args.once => Some(Duration::from_secs(5)),
        None => None,
    };
    let run_start = Instant::now();
    let mut source = match open_source(&config, run_start) {
        Ok(s) => s,
        Err(e) => return fail(format!("{file}: {e}")),
    };
    let name = source.name().to_string();
    let mut required: Vec<String> = match FlockdConfig::from_toml_str(&text, &file) {
        Ok(c) => c
            .drones
            .iter()
            .map(|d| d.mocap_body_name().to_string())
            .collect(),
        Err(_) => Vec::new(),
    };
    if required.is_empty() {
        // The mapped names (the pipeline lists them before any frame arrives).
        required = source
            .statistics()
            .map(|s| s.bodies.keys().cloned().collect())
            .unwrap_or_default();
    }
    let live = !args.once && !args.json && std::io::stdout().is_terminal();
    let interval = crate::model::saturating_secs(args.interval);
    let mut next_view = interval;
    let stdout = std::io::stdout();
    loop {
        std::thread::sleep(Duration::from_millis(10));
        let now = run_start.elapsed();
        if let Err(e) = source.poll(now) {
            eprintln!("flockd mocap: {e}");
            return Ok(ExitCode::FAILURE);
        }
        let mut stats = source.statistics().unwrap_or_default();
        for r in &required {
            stats
                .bodies
                .entry(r.clone())
                .or_insert_with(BodyStatistics::default);
        }
        let seen = |n: &String| stats.bodies.get(n).is_some_and(|b| b.accepted > 0);
        let any_seen = stats.bodies.values().any(|b| b.accepted > 0);
        let all_seen = if required.is_empty() {
            any_seen
        } else {
            required.iter().all(seen)
        };
        let timed_out = duration.is_some_and(|d| now >= d);
        let view = |stats: &SourceStatistics| {
            if args.json {
                serde_json::to_string(stats).unwrap_or_default() + "\n"
            } else {
                render(&name, stats, now)
            }
        };
        if (args.once && all_seen) || timed_out {
            let mut lock = stdout.lock();
            let _ = lock.write_all(view(&stats).as_bytes());
            let missing: Vec<&str> = required
                .iter()
                .filter(|n| !seen(n))
                .map(String::as_str)
                .collect();
            let ok = if args.once { all_seen } else { any_seen };
            if !ok {
                if missing.is_empty() {
                    eprintln!("flockd mocap: no body seen from {name} within the time limit");
                } else {
                    eprintln!("flockd mocap: never seen: {}", missing.join(", "));
                }
                if let Some(e) = &stats.last_error {
                    eprintln!("flockd mocap: last error: {e}");
                }
                return Ok(ExitCode::FAILURE);
            }
            return Ok(ExitCode::SUCCESS);
        }
        if !args.once && now >= next_view {
            next_view += interval;
            let mut lock = stdout.lock();
            if live {
                let _ = lock.write_all(b"\x1b[2J\x1b[H");
            }
            let _ = lock.write_all(view(&stats).as_bytes());
            let _ = lock.flush();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::{BodyStatistics, LinkStatistics};
    use crate::model::Vec3;

    #[test]
    fn reads_only_the_mocap_table() {
        let text = r#"
            [something_else]
            x = 1
            [mocap]
            kind = "vrpn"
            trackers = ["cf1@127.0.0.1"]
            [[mocap.bodies]]
            name = "cf1"
        "#;
        let MocapConfig::Vrpn(v) = mocap_config_from_toml(text).unwrap() else {
            panic!("vrpn expected");
        };
        assert_eq!(v.trackers, vec!["cf1@127.0.0.1"]);
        assert_eq!(v.bodies[0].name, "cf1");
        let e = mocap_config_from_toml("[mocap]\nkind = \"vrpn\"\ntrackers = []\nspeed = 3\n")
            .unwrap_err();
        assert!(e.contains("speed"), "{e}");
        assert_eq!(
            mocap_config_from_toml("x = 1").unwrap_err(),
            "no [mocap] table"
        );
    }

    #[test]
    fn view_lists_bodies_with_rate_drops_and_position() {
        let mut stats = SourceStatistics {
            connected: true,
            frames: 10,
            ..Default::default()
        };
        let mut b = BodyStatistics::default();
        b.accepted = 9;
        b.rate_hz = Some(100.0);
        b.last_position = Some(Vec3::new(1.0, -2.0, 0.5));
        b.dropped.non_finite = 1;
        stats.bodies.insert("cf1".into(), b);
        stats.bodies.insert("cf2".into(), BodyStatistics::default());
        let text = render("vrpn 127.0.0.1:3883", &stats, Duration::from_secs(2));
        assert!(text.starts_with("vrpn 127.0.0.1:3883: connected after 2.0 s — 10 frames"));
        let cf1 = text.lines().find(|l| l.starts_with("cf1")).unwrap();
        assert!(
            cf1.contains("100.0") && cf1.contains("(  1.000, -2.000,  0.500)"),
            "{cf1}"
        );
        assert!(text
            .lines()
            .any(|l| l.starts_with("cf2") && l.contains("never seen")));
        assert!(!text.contains("  127.0.0.1"), "one link: no per-link lines");
    }

    #[test]
    fn view_lists_each_server_when_there_are_several() {
        let link = |name: &str, connected: bool, error: Option<&str>| LinkStatistics {
            name: name.into(),
            connected,
            connects: u64::from(connected),
            last_error: error.map(Into::into),
            last_disconnect: error.map(Into::into),
        };
        let stats = SourceStatistics {
            links: vec![
                link("10.0.0.1:3883", true, None),
                link("10.0.0.2:3883", false, Some("connect: refused")),
            ],
            ..Default::default()
        };
        let text = render("vrpn", &stats, Duration::from_secs(1));
        assert!(text.starts_with("vrpn: NOT connected"), "{text}");
        assert!(
            text.contains("  10.0.0.1:3883: connected, 1 connects\n"),
            "{text}"
        );
        assert!(
            text.contains("  10.0.0.2:3883: NOT connected, 0 connects — connect: refused\n"),
            "{text}"
        );
    }
}

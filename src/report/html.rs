//! The report's page: one self-contained HTML document (inline style, no script, no
//! network resource) that shows a [`ReportModel`] and refers to its figures by relative
//! file name (`<stem>.svg` shown, `<stem>.png` linked).
//!
//! Contract ([`page`]): the header (config, duration, drones by name, outcome counts,
//! collisions, minimum separation, flockd version, recording format and how the file
//! ended), then one section per figure of [`Figure::ALL`] with its tables. A figure whose
//! data the recording lacks is replaced by a sentence saying what was not recorded. Every
//! text from the recording is escaped.

use std::fmt::Write;

use crate::station::evidence::FlightOutcome;

use super::build::COLLISION_M;
use super::figures::Figure;
use super::model::{Capped, RecordingState, ReportModel, PACKET_CLASSES};

const STYLE: &str = "
body { font-family: sans-serif; max-width: 1060px; margin: 1.5em auto; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
td.n, th.n { text-align: right; font-variant-numeric: tabular-nums; }
table.header th { background: #f4f4f4; width: 13em; }
thead th { background: #f4f4f4; }
figure { margin: 0.8em 0; }
figure img { width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
.note { background: #fff6dd; border: 1px solid #e8c860; padding: 0.5em 0.8em; }
.missing { color: #777; font-style: italic; }
details { margin: 0.6em 0; }
";

/// Escape text for HTML.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "–".to_string(), |v| format!("{v:.digits$}"))
}

/// `YYYY-MM-DD HH:MM:SS UTC` of a Unix time in ns (proleptic Gregorian calendar).
fn utc(unix_ns: u64) -> String {
    let secs = unix_ns / 1_000_000_000;
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    // Days since 1970-01-01 to a civil date.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

fn outcome_name(o: FlightOutcome) -> &'static str {
    match o {
        FlightOutcome::NotFlown => "not flown",
        FlightOutcome::TakeoffFailed => "takeoff failed",
        FlightOutcome::InFlight => "in flight",
        FlightOutcome::Landed => "landed",
        FlightOutcome::StoppedBlind => "stopped blind",
        FlightOutcome::Stopped => "stopped",
        FlightOutcome::Lost => "lost",
        FlightOutcome::EmergencyStopped => "e-stopped",
    }
}

/// A table: header cells (`#` prefix: numeric column) and rows of cells (already HTML).
fn table(out: &mut String, head: &[&str], rows: &[Vec<String>]) {
    out.push_str("<table><thead><tr>");
    for h in head {
        match h.strip_prefix('#') {
            Some(h) => {
                let _ = write!(out, "<th class=\"n\">{}</th>", esc(h));
            }
            None => {
                let _ = write!(out, "<th>{}</th>", esc(h));
            }
        }
    }
    out.push_str("</tr></thead><tbody>\n");
    for row in rows {
        out.push_str("<tr>");
        for (cell, h) in row.iter().zip(head) {
            if h.starts_with('#') {
                let _ = write!(out, "<td class=\"n\">{cell}</td>");
            } else {
                let _ = write!(out, "<td>{cell}</td>");
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table>\n");
}

fn dropped_note<T>(out: &mut String, list: &Capped<T>, what: &str) {
    if list.dropped > 0 {
        let _ = writeln!(
            out,
            "<p class=\"missing\">{} more {what} not listed (the first {} are).</p>",
            list.dropped,
            list.items.len()
        );
    }
}

fn figure(out: &mut String, f: Figure, alt: &str, caption: &str) {
    let stem = f.stem();
    let _ = writeln!(
        out,
        "<figure><img src=\"{stem}.svg\" alt=\"{}\"><figcaption>{caption} \
         Files: <a href=\"{stem}.svg\">{stem}.svg</a>, <a href=\"{stem}.png\">{stem}.png</a>.</figcaption></figure>",
        esc(alt)
    );
}

fn missing(out: &mut String, text: &str) {
    let _ = writeln!(out, "<p class=\"missing\">{}</p>", esc(text));
}

fn header(out: &mut String, model: &ReportModel, recording_name: &str) {
    let h = &model.header;
    let mut rows: Vec<(&str, String)> = Vec::new();
    let ended = match &h.recording {
        RecordingState::Complete => "complete".to_string(),
        RecordingState::Torn(_) => "torn, see the note below".to_string(),
    };
    rows.push((
        "Recording",
        format!(
            "{} (format {}, {ended})",
            esc(recording_name),
            h.recording_format
        ),
    ));
    rows.push((
        "Config",
        match &h.description {
            Some(d) => format!("{} — {}", esc(&h.config_source), esc(d)),
            None => esc(&h.config_source),
        },
    ));
    rows.push(("Driver", esc(&h.driver)));
    rows.push(("flockd version", esc(&h.flockd_version)));
    rows.push(("Started", utc(h.start_unix_ns)));
    rows.push(("Duration", format!("{:.1} s", h.duration_s)));
    rows.push((
        "Drones",
        format!(
            "{}: {}",
            h.drone_names.len(),
            esc(&h.drone_names.join(", "))
        ),
    ));
    rows.push(("Radios", esc(&h.radio_names.join(", "))));
    rows.push(("Swarm phases", esc(&h.phases_reached.join(" → "))));
    let o = &h.outcomes;
    rows.push((
        "Outcome",
        format!(
            "landed {}, stopped blind {}, stopped {}, lost {}, e-stopped {}, takeoff failed {}, not flown {}, in flight {}",
            o.landed, o.stopped_blind, o.stopped, o.lost, o.emergency_stopped, o.takeoff_failed,
            o.not_flown, o.in_flight
        ),
    ));
    rows.push((
        "Collisions",
        format!(
            "{} (pairs closer than {COLLISION_M} m in the mocap frames, once per approach)",
            h.collisions
        ),
    ));
    rows.push((
        "Minimum separation",
        match &h.min_separation {
            Some(c) => format!(
                "{:.3} m ({} and {} at {:.2} s)",
                c.distance_m,
                esc(&c.drones[0]),
                esc(&c.drones[1]),
                c.t
            ),
            None => "not recorded (fewer than two tracked drones in the mocap frames)".into(),
        },
    ));
    rows.push(("Failsafes", h.failsafes.to_string()));
    rows.push(("Rejected poses", h.rejected_poses.to_string()));
    rows.push(("Mocap frames", h.mocap_frames.to_string()));
    out.push_str("<table class=\"header\">\n");
    for (k, v) in rows {
        let _ = writeln!(out, "<tr><th>{k}</th><td>{v}</td></tr>");
    }
    out.push_str("</table>\n");
    if let RecordingState::Torn(detail) = &h.recording {
        let _ = writeln!(
            out,
            "<p class=\"note\"><b>Torn recording:</b> the file ends before its footer (a crash or \
             Ctrl-C); everything before the tear is shown. {}</p>",
            esc(detail)
        );
    }
    if let Some(note) = &h.config_note {
        let _ = writeln!(
            out,
            "<p class=\"note\"><b>Config:</b> the recorded config does not load with this flockd \
             ({}); drones are named from the recording, link statistics are not attributed to \
             drones.</p>",
            esc(note)
        );
    }
}

fn flock_section(out: &mut String, model: &ReportModel, figures: &[Figure]) {
    out.push_str("<h2>Flock metrics</h2>\n");
    if !figures.contains(&Figure::FlockMetrics) {
        missing(
            out,
            "No flock metrics recorded (no planning period in the recording).",
        );
        return;
    }
    let source = if model.flock.from_plans {
        "computed from the station's plans (this recording has no /flock/metrics)"
    } else {
        "from /flock/metrics"
    };
    figure(
        out,
        Figure::FlockMetrics,
        "flock metrics over time",
        &format!(
            "The paper's Fig. 4 metrics of this flight, per planning period ({} periods, {source}): \
             mean nearest-neighbour distance d_nn and the minimum separation of the planned \
             swarm, neighbourhood velocity difference D_v^nb, order parameter (1: aligned), \
             connected components of the neighbourhood graph. Shaded: take-off, flocking, landing.",
            model.flock.periods
        ),
    );
}

fn tracking_section(out: &mut String, model: &ReportModel, figures: &[Figure]) {
    out.push_str("<h2>Tracking error</h2>\n");
    if figures.contains(&Figure::TrackingError) {
        figure(
            out,
            Figure::TrackingError,
            "tracking error per drone over time",
            "Distance from each drone's measured position to its last streamed setpoint \
             (/drones/&lt;name&gt;/status, 10 Hz).",
        );
    } else {
        missing(
            out,
            "Tracking error not recorded (no /drones/<name>/status messages with a tracking error).",
        );
    }
    let rows: Vec<Vec<String>> = model
        .drones
        .iter()
        .map(|d| {
            let t = &d.tracking;
            vec![
                esc(&d.name),
                t.samples.to_string(),
                opt(t.rms_m(), 3),
                if t.samples > 0 {
                    format!("{:.3}", t.max_m)
                } else {
                    "–".into()
                },
                opt(t.flocking_rms_m(), 3),
                if t.flocking_samples > 0 {
                    format!("{:.3}", t.flocking_max_m)
                } else {
                    "–".into()
                },
                outcome_name(d.outcome).to_string(),
                esc(&d.final_phase),
            ]
        })
        .collect();
    table(
        out,
        &[
            "drone",
            "#samples",
            "#RMS (m)",
            "#max (m)",
            "#RMS flocking (m)",
            "#max flocking (m)",
            "outcome",
            "last phase",
        ],
        &rows,
    );
}

fn link_section(out: &mut String, model: &ReportModel, figures: &[Figure]) {
    out.push_str("<h2>Links</h2>\n");
    if !figures.contains(&Figure::Link) {
        missing(
            out,
            "Packets not recorded (the run had [recording] packets = false): no per-drone link statistics.",
        );
    } else {
        figure(
            out,
            Figure::Link,
            "packets per second by class per radio",
            "Packets per second in 1 s bins, by class: setpoints (full_state, …), poses \
             (ext_pose_packed, …), commands (high-level, parameters, …), emergency stop \
             (including its watchdog), downlink (carried by acks).",
        );
        let rssi = model.drones.iter().any(|d| d.link.rssi_n > 0);
        let rows: Vec<Vec<String>> = model
            .drones
            .iter()
            .map(|d| {
                let l = &d.link;
                let mut row = vec![
                    esc(&d.name),
                    esc(d.radio.as_deref().unwrap_or("–")),
                    l.unicast_sent.to_string(),
                    l.acked.to_string(),
                    (l.no_ack + l.errors).to_string(),
                    l.over_budget.to_string(),
                    opt(l.loss().map(|x| 100.0 * x), 2),
                    opt(l.mean_retries(), 2),
                    l.downlink.to_string(),
                ];
                row.push(if rssi {
                    match (l.mean_rssi_dbm(), l.rssi_min, l.rssi_max) {
                        (Some(m), Some(a), Some(b)) => format!("{m:.1} ({a} … {b})"),
                        _ => "–".into(),
                    }
                } else {
                    "not recorded".into()
                });
                row
            })
            .collect();
        table(
            out,
            &[
                "drone",
                "radio",
                "#unicasts",
                "#acked",
                "#no ack",
                "#over budget",
                "#loss (%)",
                "#retries per ack",
                "#downlink",
                "#RSSI mean (min … max) dBm",
            ],
            &rows,
        );
    }
    let rows: Vec<Vec<String>> = model
        .radios
        .iter()
        .map(|r| {
            let mut row = vec![esc(&r.name), opt(r.budget_packets_per_s, 0)];
            row.extend(r.packets.iter().map(|n| n.to_string()));
            row.push(r.peak_uplink_per_s.to_string());
            row
        })
        .collect();
    let mut head: Vec<String> = vec!["radio".into(), "#budget (packets/s)".into()];
    head.extend(PACKET_CLASSES.iter().map(|c| format!("#{c}")));
    head.push("#peak uplink (packets/s)".into());
    let head: Vec<&str> = head.iter().map(String::as_str).collect();
    out.push_str("<p>Packets recorded per radio and class:</p>\n");
    table(out, &head, &rows);
    let missing_cells = |n: usize| vec!["not recorded".to_string(); n];
    let rows: Vec<Vec<String>> = model
        .radios
        .iter()
        .map(|r| {
            let mut row = vec![esc(&r.name)];
            match &r.scheduler {
                Some(s) => {
                    let classes = [&s.estop, &s.command, &s.setpoint, &s.pose];
                    let sum = |f: fn(&crate::station::scheduler::ClassStats) -> u64| {
                        classes.iter().map(|c| f(c)).sum::<u64>().to_string()
                    };
                    let wait = classes
                        .iter()
                        .map(|c| c.queue_age_max_s)
                        .fold(0.0, f64::max);
                    row.extend([
                        sum(|c| c.sent),
                        sum(|c| c.acked),
                        sum(|c| c.no_ack),
                        sum(|c| c.over_budget),
                        format!("{:.1}", 1e3 * wait),
                    ]);
                }
                None => row.extend(missing_cells(5)),
            }
            match &r.transport {
                Some(t) => row.extend([
                    t.unicast_sent.to_string(),
                    t.unicast_acked.to_string(),
                    t.retries.to_string(),
                    t.broadcast_sent.to_string(),
                    t.downlink_received.to_string(),
                ]),
                None => row.extend(missing_cells(5)),
            }
            row
        })
        .collect();
    out.push_str(
        "<p>Counters at the end: the station's scheduler (all classes) and the radio's \
         transport:</p>\n",
    );
    table(
        out,
        &[
            "radio",
            "#scheduled sent",
            "#acked",
            "#no ack",
            "#over budget",
            "#longest queue wait (ms)",
            "#transport unicasts",
            "#acked",
            "#retries",
            "#broadcasts",
            "#downlink",
        ],
        &rows,
    );
}

fn planner_section(out: &mut String, model: &ReportModel, figures: &[Figure]) {
    out.push_str("<h2>Planner</h2>\n");
    let f = &model.flock;
    if figures.contains(&Figure::Planner) {
        figure(
            out,
            Figure::Planner,
            "solver sweeps and planner time per planning period",
            "MFA solver sweeps per planning period (mean and maximum over the robots planned), \
             and the planner's time per period when the recording has it.",
        );
    } else {
        missing(out, "No solver sweeps recorded (no MFA planning period).");
    }
    let planner = match (f.planner_ms_stats.mean(), f.planner_ms_stats.max) {
        (Some(m), Some(x)) => format!("mean {m:.2} ms, max {x:.2} ms"),
        _ => "not recorded".to_string(),
    };
    let rows = vec![
        vec!["planning periods".to_string(), f.periods.to_string()],
        vec![
            "sweeps per robot (mean over periods)".to_string(),
            opt(f.mean_sweeps_stats.mean(), 2),
        ],
        vec![
            "sweeps, most in any period".to_string(),
            opt(f.max_sweeps_stats.max, 0),
        ],
        vec!["planner time per period".to_string(), planner],
    ];
    table(out, &["quantity", "value"], &rows);
}

fn timeline_section(out: &mut String, model: &ReportModel, figures: &[Figure]) {
    out.push_str("<h2>Phases and failsafes</h2>\n");
    if figures.contains(&Figure::Timeline) {
        figure(
            out,
            Figure::Timeline,
            "phase and failsafe timeline per drone",
            "Top row: the swarm's phase; then one row per drone, coloured by its phase, with \
             a triangle at each failsafe.",
        );
    } else {
        missing(out, "No phases recorded.");
    }
    let mut rows = Vec::new();
    for d in &model.drones {
        for m in &d.failsafes.items {
            rows.push((
                m.t,
                vec![
                    format!("{:.3}", m.t),
                    esc(&d.name),
                    esc(&m.label),
                    esc(&m.detail),
                ],
            ));
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    if rows.is_empty() {
        out.push_str("<p>No failsafe fired.</p>\n");
    } else {
        let rows: Vec<Vec<String>> = rows.into_iter().map(|r| r.1).collect();
        table(out, &["#t (s)", "drone", "failsafe", "detail"], &rows);
        for d in &model.drones {
            dropped_note(out, &d.failsafes, &format!("failsafes of {}", d.name));
        }
    }
    if !model.collisions.items.is_empty() {
        let rows: Vec<Vec<String>> = model
            .collisions
            .items
            .iter()
            .map(|c| {
                vec![
                    format!("{:.3}", c.t),
                    format!("{} and {}", esc(&c.drones[0]), esc(&c.drones[1])),
                    format!("{:.3}", c.closest_m),
                ]
            })
            .collect();
        let _ = writeln!(out, "<h3>Collisions (closer than {COLLISION_M} m)</h3>");
        table(out, &["#t (s)", "drones", "#closest (m)"], &rows);
        dropped_note(out, &model.collisions, "collisions");
    }
}

fn log_section(out: &mut String, model: &ReportModel) {
    out.push_str("<h2>Log</h2>\n");
    if model.log.seen() == 0 {
        missing(out, "No /log messages recorded.");
        return;
    }
    let level = |l: u8| match l {
        1 => "debug",
        2 => "info",
        3 => "warning",
        4 => "error",
        5 => "fatal",
        _ => "unknown",
    };
    let _ = writeln!(
        out,
        "<details><summary>{} log lines (phase changes, failsafes, operator commands, rejected poses)</summary>",
        model.log.seen()
    );
    let rows: Vec<Vec<String>> = model
        .log
        .items
        .iter()
        .map(|l| {
            vec![
                format!("{:.3}", l.t),
                level(l.level).to_string(),
                esc(&l.name),
                esc(&l.message),
            ]
        })
        .collect();
    table(out, &["#t (s)", "level", "source", "message"], &rows);
    dropped_note(out, &model.log, "log lines");
    out.push_str("</details>\n");
}

/// The page for `model`, whose figures `figures` were written beside it; `recording_name`
/// names the recording in the title.
pub fn page(model: &ReportModel, figures: &[Figure], recording_name: &str) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>flockd report: {name}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>Flight report: {name}</h1>\n",
        name = esc(recording_name)
    );
    header(&mut out, model, recording_name);
    flock_section(&mut out, model, figures);
    tracking_section(&mut out, model, figures);
    link_section(&mut out, model, figures);
    planner_section(&mut out, model, figures);
    timeline_section(&mut out, model, figures);
    log_section(&mut out, model);
    let _ = writeln!(
        out,
        "<p class=\"missing\">Written by flockd {} (flockd report).</p>\n</body>\n</html>",
        env!("CARGO_PKG_VERSION")
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
    }

    #[test]
    fn unix_times_read_as_utc_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        // 2000-03-01 12:34:56 UTC (after a leap day).
        assert_eq!(utc(951_914_096_000_000_000), "2000-03-01 12:34:56 UTC");
    }
}

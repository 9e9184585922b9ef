//! `flockd report`: the page and figures of a recorded sim flight, its header against the
//! sim's own summary, no overwriting, corrupt and torn recordings, format 1.

use std::path::{Path, PathBuf};

use flockd::config::FlockdConfig;
use flockd::drive::sim::{run_sim, SimOptions, SimReport};
use flockd::report::model::RecordingState;
use flockd::report::read_recording;

use crate::common::bin::flockd;

/// A short 4-drone flight (takeoff, 2 s of flocking, landing) recorded to `dir/flight.mcap`.
fn record_flight(dir: &Path) -> (PathBuf, SimReport) {
    let mut config = FlockdConfig::default_config().unwrap();
    config.drones.truncate(4);
    config.flocking.k = 2;
    let path = dir.join("flight.mcap");
    let options = SimOptions {
        mission_s: Some(2.0),
        record: Some(path.clone()),
        config_source: "four drones".into(),
        ..Default::default()
    };
    let report = run_sim(&config, &options).unwrap();
    assert!(report.finished, "the recorded flight did not finish");
    (path, report)
}

fn report(args: &[&std::ffi::OsStr]) -> std::process::Output {
    flockd().arg("report").args(args).output().unwrap()
}

/// Every `src="…"` and `href="…"` of the page.
fn references(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    for attr in ["src=\"", "href=\""] {
        for part in html.split(attr).skip(1) {
            if let Some(end) = part.find('"') {
                out.push(part[..end].to_string());
            }
        }
    }
    out
}

#[test]
fn a_sim_flight_gets_a_page_whose_figures_exist_and_whose_header_matches_the_sim() {
    let dir = tempfile::tempdir().unwrap();
    let (path, sim) = record_flight(dir.path());
    let out_dir = dir.path().join("out");
    let out = report(&[path.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let html = std::fs::read_to_string(out_dir.join("index.html")).unwrap();

    // Every figure file the page refers to exists, and it refers to all five figures,
    // each as SVG and PNG; nothing comes from the network.
    let refs = references(&html);
    for stem in [
        "flock_metrics",
        "tracking_error",
        "link",
        "planner",
        "timeline",
    ] {
        for ext in ["svg", "png"] {
            let file = format!("{stem}.{ext}");
            assert!(refs.contains(&file), "the page does not refer to {file}");
        }
    }
    for r in &refs {
        assert!(!r.contains("://"), "network resource {r}");
        let file = out_dir.join(r);
        assert!(file.is_file(), "{r} is referred to but missing");
        assert!(
            std::fs::metadata(&file).unwrap().len() > 1000,
            "{r} is empty"
        );
    }
    let png = std::fs::read(out_dir.join("timeline.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(out_dir.join("tracking_error.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..40]);

    // Every drone is named on the page and in the tracking-error legend.
    for d in &sim.per_drone {
        assert!(html.contains(&format!("<td>{}</td>", d.name)), "{}", d.name);
        // plotters writes each text on its own line.
        assert!(
            svg.contains(&format!("\n{}\n", d.name)),
            "{} not in the legend",
            d.name
        );
    }

    // The header's numbers are the sim's: collisions, landed, minimum separation (the
    // mocap frames' positions are the sim's true ones plus 0.5 mm noise, 5 ms late).
    let model = read_recording(&path).unwrap();
    let h = &model.header;
    assert_eq!(h.recording, RecordingState::Complete);
    assert_eq!(h.collisions, sim.collisions);
    assert_eq!(h.outcomes, sim.outcomes);
    assert_eq!(h.drone_names.len(), sim.drones);
    let min = h.min_separation.as_ref().unwrap().distance_m;
    assert!(
        (min - sim.min_separation_m).abs() < 0.01,
        "report {min} m, sim {} m",
        sim.min_separation_m
    );
    assert!(
        (h.duration_s - sim.sim_time_s).abs() < 0.1,
        "{} vs {}",
        h.duration_s,
        sim.sim_time_s
    );
    let o = &sim.outcomes;
    assert!(html.contains(&format!(
        "landed {}, stopped blind {}, stopped {}, lost {}",
        o.landed, o.stopped_blind, o.stopped, o.lost
    )));
    assert!(html.contains(&format!("<th>Collisions</th><td>{} (", sim.collisions)));
    assert!(html.contains(&format!("{min:.3} m (")));
    assert!(html.contains("four drones"));
    assert!(html.contains(&format!(
        "format {}, complete",
        flockd::record::FORMAT_VERSION
    )));
    // Flock metrics per period, and the tracking error the sim measured during flocking.
    assert!(model.flock.periods > 5, "{}", model.flock.periods);
    let worst = model
        .drones
        .iter()
        .map(|d| d.tracking.flocking_max_m)
        .fold(0.0, f64::max);
    assert!(
        worst > 0.0 && worst < 5.0 * sim.tracking_error_max_m.max(0.01),
        "report {worst} m, sim {} m",
        sim.tracking_error_max_m
    );
    assert!(model.drones.iter().all(|d| d.link.acked > 0));
}

#[test]
fn a_report_is_never_overwritten_without_force_and_force_leaves_other_files_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = record_flight(dir.path());
    // The default directory sits beside the recording.
    let out_dir = dir.path().join("flight_report");
    let first = report(&[path.as_os_str()]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(out_dir.join("index.html").is_file());
    let before = std::fs::read(out_dir.join("index.html")).unwrap();
    std::fs::write(out_dir.join("notes.txt"), "mine").unwrap();

    let again = report(&[path.as_os_str()]);
    assert_eq!(again.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(stderr.contains("already exists"), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    assert_eq!(std::fs::read(out_dir.join("index.html")).unwrap(), before);

    std::fs::remove_file(out_dir.join("index.html")).unwrap();
    let forced = report(&[path.as_os_str(), "--force".as_ref()]);
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    assert!(out_dir.join("index.html").is_file());
    assert_eq!(
        std::fs::read_to_string(out_dir.join("notes.txt")).unwrap(),
        "mine"
    );
}

/// The top-level chunks of an MCAP file: (offset, body length).
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            out.push((pos, len));
        }
        if op == 0x02 {
            break;
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn a_corrupt_recording_fails_naming_file_and_offset_and_a_torn_one_gets_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = record_flight(dir.path());
    let bytes = std::fs::read(&path).unwrap();
    let all = chunks(&bytes);
    assert!(all.len() >= 3, "{} chunks", all.len());
    let (offset, len) = all[all.len() / 2];

    let corrupt = dir.path().join("corrupt.mcap");
    let mut b = bytes.clone();
    b[offset + 1..offset + 9].copy_from_slice(&((1u64 << 48) - 1).to_le_bytes());
    std::fs::write(&corrupt, &b).unwrap();
    let out_dir = dir.path().join("corrupt_out");
    let out = report(&[corrupt.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("corrupt.mcap"), "{stderr}");
    assert!(
        stderr.contains(&format!("corrupt record at byte {offset}")),
        "{stderr}"
    );
    assert!(!out_dir.join("index.html").exists());

    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, "not a recording at all").unwrap();
    let out = report(&[not_mcap.as_os_str()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an MCAP file"));

    let torn = dir.path().join("torn.mcap");
    std::fs::write(&torn, &bytes[..offset + 9 + len / 2]).unwrap();
    let out_dir = dir.path().join("torn_out");
    let out = report(&[torn.as_os_str(), "--out".as_ref(), out_dir.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(&format!("torn at byte {offset}")),
        "{stdout}"
    );
    let html = std::fs::read_to_string(out_dir.join("index.html")).unwrap();
    assert!(html.contains("Torn recording"), "no torn note");
    assert!(html.contains(&format!("torn at byte {offset}")));
    assert!(html.contains(&format!("format {}, torn", flockd::record::FORMAT_VERSION)));
}

#[test]
fn a_format_1_recording_gets_its_flock_metrics_from_the_plans() {
    // Written by flockd's format-1 writer (no /flock/metrics, no drone status topics).
    let packed = include_bytes!("../fixtures/recordings/v1_sim_two_drones.mcap.zst");
    let bytes = zstd::decode_all(&packed[..]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v1.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let model = read_recording(&path).unwrap();
    assert_eq!(model.header.recording_format, 1);
    assert!(model.flock.from_plans);
    assert!(model.flock.periods > 0);
    assert!(model.header.mocap_frames > 0);
    assert!(model.header.min_separation.is_some());
    let out = report(&[path.as_os_str()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let html = std::fs::read_to_string(dir.path().join("v1_report/index.html")).unwrap();
    assert!(html.contains("computed from the station's plans"));
    assert!(html.contains("Tracking error not recorded"));
}

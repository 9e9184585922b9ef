//! The live lines `flockd fly` writes on stderr: one line per operator request it receives
//! (`flockd ctl …`) with its answer, and a periodic status line (time, swarm phase, drones
//! airborne, link quality, failsafes) every `interval` of flight time.
//!
//! Contract: [`FlyStatusLog::tick`] is called every core step with the flight time; it
//! writes at most one line per `interval` (the first at `interval`). Lines go to the given
//! writer (stderr in `flockd fly`); a failed write is ignored, the flight never waits on it.
//! Phases and failsafes are written by their serialized names, as in every other output.

use std::io::Write;
use std::time::Duration;

use super::operator_socket::{Request, Response};
use crate::station::io::StatusReport;

/// Writes the request and status lines (see the module docs).
pub struct FlyStatusLog {
    interval: Duration,
    next: Duration,
    out: Box<dyn Write + Send>,
}

impl FlyStatusLog {
    pub fn new(interval: Duration, out: Box<dyn Write + Send>) -> Self {
        Self {
            interval,
            next: interval,
            out,
        }
    }

    /// Whether a status line is due at flight time `now` (then call [`Self::status`]).
    pub fn due(&self, now: Duration) -> bool {
        now >= self.next
    }

    /// Write the status line for `report` and schedule the next one.
    pub fn status(&mut self, now: Duration, report: &StatusReport) {
        while self.next <= now {
            self.next += self.interval.max(Duration::from_millis(1));
        }
        let _ = writeln!(self.out, "flockd fly: {}", status_line(report));
    }

    /// Write what an operator asked for and what the daemon answered.
    pub fn log_request(&mut self, now: Duration, request: Request, answer: &Response) {
        let _ = writeln!(
            self.out,
            "flockd fly: {}",
            request_line(now, request, answer)
        );
    }
}

/// `ctl <request> at t s: <answer>`.
pub fn request_line(now: Duration, request: Request, answer: &Response) -> String {
    let name = match request {
        Request::Status => "status",
        Request::Land => "land",
        Request::Estop => "estop",
        Request::Takeoff => "takeoff",
    };
    let said = match (&answer.message, &answer.error) {
        (_, Some(e)) => e.clone(),
        (Some(m), None) => m.clone(),
        (None, None) if answer.status.is_some() => "status sent".to_string(),
        (None, None) => String::new(),
    };
    format!("ctl {name} at {:.1} s: {said}", now.as_secs_f64())
}

/// `t 12.0 s, phase flock, airborne 8/10, link 98.5% (lowest 91.0% cf3), failsafes: cf4 tracking_stale`.
pub fn status_line(report: &StatusReport) -> String {
    let n = report.drones.len();
    let airborne = report
        .drones
        .iter()
        .filter(|d| d.phase.is_airborne())
        .count();
    let mean_link = if n == 0 {
        0.0
    } else {
        report.drones.iter().map(|d| d.link_quality).sum::<f64>() / n as f64
    };
    let lowest = report
        .drones
        .iter()
        .min_by(|a, b| a.link_quality.total_cmp(&b.link_quality));
    let link = match lowest {
        Some(d) if n > 1 => format!(
            "link {:.1}% (lowest {:.1}% {})",
            100.0 * mean_link,
            100.0 * d.link_quality,
            d.name
        ),
        _ => format!("link {:.1}%", 100.0 * mean_link),
    };
    let failsafes: Vec<String> = report
        .drones
        .iter()
        .filter_map(|d| d.failsafe.map(|f| format!("{} {}", d.name, f.name())))
        .collect();
    format!(
        "t {:.1} s, phase {}, airborne {airborne}/{n}, {link}, failsafes: {}",
        report.t,
        report.phase.name(),
        if failsafes.is_empty() {
            "none".to_string()
        } else {
            failsafes.join(", ")
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DroneIndex;
    use crate::station::flight::{DronePhase, SwarmPhase};
    use crate::station::io::DroneStatus;
    use crate::station::safety::Failsafe;

    fn drone(i: usize, phase: DronePhase, link: f64, failsafe: Option<Failsafe>) -> DroneStatus {
        DroneStatus {
            drone: DroneIndex(i),
            name: format!("cf{}", i + 1),
            phase,
            failsafe,
            position: None,
            tracking_stale: false,
            link_quality: link,
            protocol_version: Some(12),
        }
    }

    fn report() -> StatusReport {
        StatusReport {
            t: 12.04,
            phase: SwarmPhase::Flock,
            drones: vec![
                drone(0, DronePhase::Flocking, 1.0, None),
                drone(1, DronePhase::Landing, 0.8, Some(Failsafe::TrackingStale)),
                drone(2, DronePhase::Landed, 0.9, None),
            ],
            radios: Vec::new(),
            tracker: Default::default(),
            station: None,
            stations: Vec::new(),
        }
    }

    #[test]
    fn the_status_line_names_phase_airborne_links_and_failsafes() {
        assert_eq!(
            status_line(&report()),
            "t 12.0 s, phase flock, airborne 2/3, link 90.0% (lowest 80.0% cf2), failsafes: cf2 tracking_stale"
        );
    }

    /// A writer the test can read back.
    #[derive(Clone, Default)]
    struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
    impl Write for Shared {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn status_lines_come_once_per_interval_and_requests_each_time() {
        let out = Shared::default();
        let mut log = FlyStatusLog::new(Duration::from_secs(5), Box::new(out.clone()));
        let mut lines = 0;
        for ms in (0..=12_000).step_by(1) {
            let now = Duration::from_millis(ms);
            if log.due(now) {
                log.status(now, &report());
                lines += 1;
            }
        }
        assert_eq!(lines, 2, "at 5 s and 10 s");
        log.log_request(
            Duration::from_millis(7_300),
            Request::Takeoff,
            &Response::error("refused: the swarm is already flying"),
        );
        let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
        assert!(
            text.ends_with(
                "flockd fly: ctl takeoff at 7.3 s: refused: the swarm is already flying\n"
            ),
            "{text}"
        );
    }
}

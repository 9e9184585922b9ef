//! Progress of a long `flockd sim`: on a terminal a progress bar with the simulated time,
//! the swarm phase and an ETA (indicatif, on stderr); when stderr is not a terminal (a log
//! file, a pipe) one plain line every [`PLAIN_EVERY`] of wall time instead, so short runs
//! print nothing extra and logs carry no control codes. Stdout is never touched.

use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::drive::sim::{ProgressHook, SimProgress};

/// Wall time between two plain progress lines.
pub const PLAIN_EVERY: Duration = Duration::from_secs(5);

/// The progress display of one run; [`SimProgressDisplay::finish`] clears the bar.
pub struct SimProgressDisplay {
    bar: Option<ProgressBar>,
    hook: ProgressHook,
}

impl SimProgressDisplay {
    /// A bar on a terminal, plain lines otherwise.
    pub fn for_stderr() -> Self {
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(0), ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {msg} ({elapsed} elapsed, ETA {eta})")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let shown = bar.clone();
            let hook = ProgressHook(Arc::new(move |p: &SimProgress| {
                // Tenths of a simulated second: the ETA follows the simulation's pace.
                let len = (10.0 * p.expected_s.max(p.t_s)).ceil() as u64;
                shown.set_length(len);
                shown.set_position((10.0 * p.t_s) as u64);
                shown.set_message(progress_text(p));
            }));
            Self {
                bar: Some(bar),
                hook,
            }
        } else {
            let last = Mutex::new(Instant::now());
            let hook = ProgressHook(Arc::new(move |p: &SimProgress| {
                let Ok(mut last) = last.lock() else { return };
                if last.elapsed() >= PLAIN_EVERY {
                    *last = Instant::now();
                    eprintln!("flockd sim: {}", progress_text(p));
                }
            }));
            Self { bar: None, hook }
        }
    }

    pub fn hook(&self) -> ProgressHook {
        self.hook.clone()
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `12.0 of ~35.5 s simulated, phase flock, 10/10 airborne`.
pub fn progress_text(p: &SimProgress) -> String {
    format!(
        "{:.1} of ~{:.1} s simulated, phase {}, {}/{} airborne",
        p.t_s,
        p.expected_s.max(p.t_s),
        p.phase.name(),
        p.airborne,
        p.drones
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::station::flight::SwarmPhase;

    #[test]
    fn the_progress_text_names_time_phase_and_airborne_drones() {
        let p = SimProgress {
            t_s: 12.0,
            expected_s: 35.5,
            phase: SwarmPhase::TakeOff,
            airborne: 7,
            drones: 10,
        };
        assert_eq!(
            progress_text(&p),
            "12.0 of ~35.5 s simulated, phase take_off, 7/10 airborne"
        );
    }
}

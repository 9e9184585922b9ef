//! The planner beside the flight loop: answers the core's [`PlanRequest`]s.
//!
//! The core asks for a plan in its outputs and takes the answer as an input (see
//! `station::planner`). A [`PlanWorker`] holds the driver's `PlannerGlue` and answers:
//!
//! - [`PlanWorker::inline`] solves on the caller's thread when the request is submitted and
//!   hands the answer over at the next [`PlanWorker::collect`] — the virtual-time drivers
//!   (`sim`, replay, tests), where the step after the request sees the plan, whatever the
//!   solve took, so a run is a function of its config.
//! - [`PlanWorker::spawn`] solves on its own thread (`flockd-planner`; rayon inside the
//!   controller) — the real-time driver, whose loop keeps sending setpoints and poses
//!   while the swarm is solved. One request waits at most: a newer request replaces one
//!   not yet started (latest wins), so a planner slower than the planning period never
//!   queues work without bound; the core counts what it never got back as dropped.
//!
//! Each answer is a function of its request alone (`PlannerGlue::answer`), so skipped
//! requests change no other answer and replay computes the same plans again.
//! [`PlanWorker::solve_times`] gives the wall time of each solve for reports; it never
//! enters the core.

use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::station::planner::PlannerGlue;
use crate::station::{PlanAnswer, PlanRequest};

/// The slot a threaded worker takes its next request from.
#[derive(Default)]
struct Slot {
    request: Option<PlanRequest>,
    closed: bool,
}

type SharedSlot = Arc<(Mutex<Slot>, Condvar)>;

/// Solve wall time of one answered request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveTime {
    pub request: u64,
    pub solve: Duration,
}

/// Answers plan requests (see the module docs).
pub struct PlanWorker {
    mode: Mode,
}

enum Mode {
    Inline {
        planner: Box<PlannerGlue>,
        ready: Vec<PlanAnswer>,
        times: Vec<SolveTime>,
    },
    Thread {
        slot: SharedSlot,
        answers: mpsc::Receiver<(PlanAnswer, SolveTime)>,
        handle: Option<JoinHandle<()>>,
        times: Vec<SolveTime>,
    },
}

impl std::fmt::Debug for PlanWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self.mode {
            Mode::Inline { .. } => "PlanWorker::Inline",
            Mode::Thread { .. } => "PlanWorker::Thread",
        })
    }
}

impl PlanWorker {
    /// Solve on the caller's thread (see the module docs).
    pub fn inline(planner: PlannerGlue) -> Self {
        Self {
            mode: Mode::Inline {
                planner: Box::new(planner),
                ready: Vec::new(),
                times: Vec::new(),
            },
        }
    }

    /// Solve on a planner thread (see the module docs).
    pub fn spawn(mut planner: PlannerGlue) -> std::io::Result<Self> {
        let slot: SharedSlot = Arc::new((Mutex::new(Slot::default()), Condvar::new()));
        let (tx, answers) = mpsc::channel();
        let worker_slot = Arc::clone(&slot);
        let handle = std::thread::Builder::new()
            .name("flockd-planner".into())
            .spawn(move || {
                let (lock, wake) = &*worker_slot;
                loop {
                    let request = {
                        let Ok(mut slot) = lock.lock() else { return };
                        loop {
                            if let Some(r) = slot.request.take() {
                                break r;
                            }
                            if slot.closed {
                                return;
                            }
                            slot = match wake.wait(slot) {
                                Ok(s) => s,
                                Err(_) => return,
                            };
                        }
                    };
                    let started = Instant::now();
                    let answer = planner.answer(&request);
                    let time = SolveTime {
                        request: request.id,
                        solve: started.elapsed(),
                    };
                    if tx.send((answer, time)).is_err() {
                        return;
                    }
                }
            })?;
        Ok(Self {
            mode: Mode::Thread {
                slot,
                answers,
                handle: Some(handle),
                times: Vec::new(),
            },
        })
    }

    /// Start answering `request`.
    pub fn submit(&mut self, request: PlanRequest) {
        match &mut self.mode {
            Mode::Inline {
                planner,
                ready,
                times,
            } => {
                let started = Instant::now();
                ready.push(planner.answer(&request));
                times.push(SolveTime {
                    request: request.id,
                    solve: started.elapsed(),
                });
            }
            Mode::Thread { slot, .. } => {
                // A request not started yet is replaced (the core counts it as dropped).
                let (lock, wake) = &**slot;
                if let Ok(mut s) = lock.lock() {
                    s.request = Some(request);
                    wake.notify_one();
                }
            }
        }
    }

    /// The answers finished since the last call (never blocks), in request order.
    pub fn collect(&mut self) -> Vec<PlanAnswer> {
        match &mut self.mode {
            Mode::Inline { ready, .. } => std::mem::take(ready),
            Mode::Thread { answers, times, .. } => {
                let mut out = Vec::new();
                while let Ok((answer, time)) = answers.try_recv() {
                    times.push(time);
                    out.push(answer);
                }
                out
            }
        }
    }

    /// Wait up to `timeout` for the next answer of a planner thread (tests and drivers
    /// that have nothing else to do); an inline worker returns what is ready.
    pub fn collect_within(&mut self, timeout: Duration) -> Vec<PlanAnswer> {
        match &mut self.mode {
            Mode::Inline { .. } => self.collect(),
            Mode::Thread { answers, times, .. } => match answers.recv_timeout(timeout) {
                Ok((answer, time)) => {
                    times.push(time);
                    let mut out = vec![answer];
                    out.extend(self.collect());
                    out
                }
                Err(_) => Vec::new(),
            },
        }
    }

    /// Wall time of every solve collected so far, and empties the list.
    pub fn take_solve_times(&mut self) -> Vec<SolveTime> {
        match &mut self.mode {
            Mode::Inline { times, .. } | Mode::Thread { times, .. } => std::mem::take(times),
        }
    }
}

impl Drop for PlanWorker {
    /// A planner thread finishes its solve, if any, and stops.
    fn drop(&mut self) {
        if let Mode::Thread { slot, handle, .. } = &mut self.mode {
            let (lock, wake) = &**slot;
            if let Ok(mut s) = lock.lock() {
                s.closed = true;
                s.request = None;
            }
            wake.notify_all();
            if let Some(h) = handle.take() {
                let _ = h.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flocking::{ControllerConfig, RobotInput};
    use crate::model::Vec3;

    fn request(id: u64) -> PlanRequest {
        PlanRequest {
            id,
            due: Duration::from_millis(200 * id),
            robots: (0..4)
                .map(|i| RobotInput::active(Vec3::new(i as f64 * 1.5, 0.0, 1.0), Vec3::zeros()))
                .collect(),
        }
    }

    fn glue() -> PlannerGlue {
        PlannerGlue::new(&ControllerConfig::default(), 4, 7, 5.0).unwrap()
    }

    #[test]
    fn a_planner_thread_answers_what_the_inline_planner_answers() {
        let mut inline = PlanWorker::inline(glue());
        let mut thread = PlanWorker::spawn(glue()).unwrap();
        for id in 0..3 {
            inline.submit(request(id));
            thread.submit(request(id));
            let a = inline.collect();
            let b = thread.collect_within(Duration::from_secs(60));
            assert_eq!(a.len(), 1);
            assert_eq!(a, b);
            assert_eq!(a[0].request, id);
        }
        assert_eq!(inline.take_solve_times().len(), 3);
        assert_eq!(thread.take_solve_times().len(), 3);
    }

    #[test]
    fn an_answer_depends_on_its_request_alone() {
        let mut all = PlanWorker::inline(glue());
        let mut skipping = PlanWorker::inline(glue());
        for id in 0..4 {
            all.submit(request(id));
        }
        skipping.submit(request(3));
        let last = all.collect().pop().unwrap();
        assert_eq!(skipping.collect(), vec![last]);
    }
}

//! Failure drills at the simulated edges: the faults a driver injects around a simulated
//! swarm, never inside the core.
//!
//! A [`SimFault`] comes from the config's `[[sim.faults]]` table ([`from_config`]: drones and
//! radios by name) or from a test ([`super::sim::SimOptions::faults`]: drones by index).
//! Both drivers that fly simulated drones use them the same way: `flockd sim`, and
//! `flockd fly` for its `sim://` drones.
//!
//! Where each fault acts:
//! - link cuts and loss bursts: in the `transport::fault::FaultInjector` around each
//!   simulated radio ([`transport_faults`]);
//! - link latency: in the simulated radio itself, which delays delivery in the world's
//!   virtual time ([`latency_windows`]);
//! - mocap outages: as scheduled outages of the simulated mocap ([`mocap_outages`]);
//! - NaN poses and extra position noise: on the frames the mocap delivered, before the core
//!   sees them ([`MocapTamper`], seeded so a run stays reproducible).
//!
//! Times are seconds of run time; a time too large for a `Duration` means "never".

use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::sim_world::SimSwarm;
use crate::config::{ConfigError, FaultDrill, FlockdConfig};
use crate::mocap::config::SimMocapOutage;
use crate::model::MocapFrame;
use crate::transport::fault::Fault;
use crate::transport::sim::{LatencyTarget, LatencyWindow};

/// A fault injected by the driver; `drone` is a `[[drones]]` index, `radio` a `[[radios]]`
/// index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "fault", rename_all = "snake_case")]
pub enum SimFault {
    /// The drone's rigid body is missing from every mocap frame in `[from_s, to_s)`.
    MocapOutage {
        drone: usize,
        from_s: f64,
        to_s: f64,
    },
    /// The drone's mocap position is NaN in every frame in `[from_s, to_s)`.
    NanPoses {
        drone: usize,
        from_s: f64,
        to_s: f64,
    },
    /// Nothing reaches the drone and nothing comes back from `from_s` on (until `to_s`).
    LinkCut {
        drone: usize,
        from_s: f64,
        to_s: Option<f64>,
    },
    /// Every packet on the radio is lost with `probability` in `[from_s, to_s)`.
    LossBurst {
        radio: usize,
        from_s: f64,
        to_s: f64,
        probability: f64,
    },
    /// Extra Gaussian position noise (σ = `noise_m` per axis) on one drone's poses, or on
    /// every body when `drone` is `None`, in `[from_s, to_s)`.
    MocapNoise {
        drone: Option<usize>,
        from_s: f64,
        to_s: f64,
        noise_m: f64,
    },
    /// `latency_ms` more before the drone (or every drone of `radio`, or every drone when
    /// both are `None`) handles what was sent to it, in `[from_s, to_s)`.
    LinkLatency {
        drone: Option<usize>,
        radio: Option<usize>,
        from_s: f64,
        to_s: f64,
        latency_ms: f64,
    },
}

fn active(from_s: f64, to_s: Option<f64>, now: Duration) -> bool {
    let t = now.as_secs_f64();
    t >= from_s && to_s.is_none_or(|e| t < e)
}

/// Seconds as a `Duration`; negative or NaN is zero, too large is "never".
fn at(secs: f64) -> Duration {
    crate::model::saturating_secs(secs)
}

/// The config's `[[sim.faults]]` with names resolved to indices. Errors name the entry.
pub fn from_config(config: &FlockdConfig) -> Result<Vec<SimFault>, ConfigError> {
    let drone = |i: usize, name: &str| {
        config
            .drones
            .iter()
            .position(|d| d.name == name)
            .ok_or_else(|| {
                ConfigError::invalid(
                    format!("sim.faults[{i}].drone"),
                    format!("no drone named `{name}`"),
                )
            })
    };
    let radio = |i: usize, name: &str| {
        config
            .radios
            .iter()
            .position(|r| r.name == name)
            .ok_or_else(|| {
                ConfigError::invalid(
                    format!("sim.faults[{i}].radio"),
                    format!("no radio named `{name}`"),
                )
            })
    };
    config
        .sim
        .faults
        .iter()
        .enumerate()
        .map(|(i, f)| {
            Ok(match f {
                FaultDrill::LinkCut {
                    drone: d,
                    from_s,
                    until_s,
                } => SimFault::LinkCut {
                    drone: drone(i, d)?,
                    from_s: *from_s,
                    to_s: *until_s,
                },
                FaultDrill::LossBurst {
                    radio: r,
                    from_s,
                    until_s,
                    probability,
                } => SimFault::LossBurst {
                    radio: radio(i, r)?,
                    from_s: *from_s,
                    to_s: *until_s,
                    probability: *probability,
                },
                FaultDrill::MocapOutage {
                    drone: d,
                    from_s,
                    until_s,
                } => SimFault::MocapOutage {
                    drone: drone(i, d)?,
                    from_s: *from_s,
                    to_s: until_s.unwrap_or(f64::INFINITY),
                },
                FaultDrill::NanPoses {
                    drone: d,
                    from_s,
                    until_s,
                } => SimFault::NanPoses {
                    drone: drone(i, d)?,
                    from_s: *from_s,
                    to_s: *until_s,
                },
                FaultDrill::LinkLatency {
                    drone: d,
                    radio: r,
                    from_s,
                    until_s,
                    latency_ms,
                } => SimFault::LinkLatency {
                    drone: d.as_deref().map(|d| drone(i, d)).transpose()?,
                    radio: r.as_deref().map(|r| radio(i, r)).transpose()?,
                    from_s: *from_s,
                    to_s: *until_s,
                    latency_ms: *latency_ms,
                },
                FaultDrill::MocapNoise {
                    drone: d,
                    from_s,
                    until_s,
                    noise_m,
                } => SimFault::MocapNoise {
                    drone: d.as_deref().map(|d| drone(i, d)).transpose()?,
                    from_s: *from_s,
                    to_s: *until_s,
                    noise_m: *noise_m,
                },
            })
        })
        .collect()
}

/// The link cuts and loss bursts of `radio`, for its fault injector.
pub fn transport_faults(faults: &[SimFault], swarm: &SimSwarm, radio: usize) -> Vec<Fault> {
    faults
        .iter()
        .filter_map(|f| match f {
            SimFault::LinkCut {
                drone,
                from_s,
                to_s,
            } => swarm
                .spec_of_drone(*drone)
                .filter(|s| usize::from(s.channel) == radio)
                .map(|s| Fault::LinkCut {
                    address: s.address,
                    from: at(*from_s),
                    until: to_s.map(at),
                }),
            SimFault::LossBurst {
                radio: r,
                from_s,
                to_s,
                probability,
            } if *r == radio => Some(Fault::LossBurst {
                from: at(*from_s),
                until: at(*to_s),
                probability: probability.clamp(0.0, 1.0),
            }),
            _ => None,
        })
        .collect()
}

/// The extra link latencies of `radio`, for its simulated radio.
pub fn latency_windows(faults: &[SimFault], swarm: &SimSwarm, radio: usize) -> Vec<LatencyWindow> {
    faults
        .iter()
        .filter_map(|f| {
            let SimFault::LinkLatency {
                drone,
                radio: r,
                from_s,
                to_s,
                latency_ms,
            } = f
            else {
                return None;
            };
            let target = match (drone, r) {
                (Some(d), _) => {
                    let spec = swarm
                        .spec_of_drone(*d)
                        .filter(|s| usize::from(s.channel) == radio)?;
                    LatencyTarget::Drone(spec.address)
                }
                (None, Some(r)) if *r != radio => return None,
                (None, _) => LatencyTarget::Radio,
            };
            Some(LatencyWindow {
                target,
                from: at(*from_s),
                until: at(*to_s),
                extra: at(latency_ms / 1000.0),
            })
        })
        .collect()
}

/// The scheduled mocap outages, for the simulated mocap.
pub fn mocap_outages(faults: &[SimFault], swarm: &SimSwarm) -> Vec<SimMocapOutage> {
    faults
        .iter()
        .filter_map(|f| match f {
            SimFault::MocapOutage {
                drone,
                from_s,
                to_s,
            } => swarm.spec_of_drone(*drone).map(|s| SimMocapOutage {
                body: s.name.clone(),
                from_s: *from_s,
                until_s: to_s.is_finite().then_some(*to_s),
            }),
            _ => None,
        })
        .collect()
}

/// Tampers with delivered mocap frames: NaN poses and extra noise (see the module docs).
pub struct MocapTamper {
    /// (the body it hits, `None` for every body; the fault)
    faults: Vec<(Option<String>, SimFault)>,
    rng: ChaCha8Rng,
}

impl MocapTamper {
    /// The frame faults of `faults`, with bodies named after `swarm`'s drones.
    pub fn new(faults: &[SimFault], swarm: &SimSwarm, seed: u64) -> Self {
        let body = |drone: usize| swarm.spec_of_drone(drone).map(|s| s.name.clone());
        let faults = faults
            .iter()
            .filter_map(|f| match f {
                SimFault::NanPoses { drone, .. } => body(*drone).map(|b| (Some(b), f.clone())),
                SimFault::MocapNoise { drone: Some(d), .. } => {
                    body(*d).map(|b| (Some(b), f.clone()))
                }
                SimFault::MocapNoise { drone: None, .. } => Some((None, f.clone())),
                _ => None,
            })
            .collect();
        Self {
            faults,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Apply the faults active at `now` to `frames`.
    pub fn apply(&mut self, frames: &mut [MocapFrame], now: Duration) {
        for (body, fault) in &self.faults {
            let hits = |name: &str| body.as_deref().is_none_or(|b| b == name);
            match fault {
                SimFault::NanPoses { from_s, to_s, .. } if active(*from_s, Some(*to_s), now) => {
                    for b in frames.iter_mut().flat_map(|f| f.bodies.iter_mut()) {
                        if hits(&b.name) {
                            b.position.x = f64::NAN;
                        }
                    }
                }
                SimFault::MocapNoise {
                    from_s,
                    to_s,
                    noise_m,
                    ..
                } if active(*from_s, Some(*to_s), now) => {
                    let Ok(normal) = Normal::new(0.0, noise_m.max(0.0)) else {
                        continue;
                    };
                    for b in frames.iter_mut().flat_map(|f| f.bodies.iter_mut()) {
                        if hits(&b.name) {
                            for k in 0..3 {
                                b.position[k] += normal.sample(&mut self.rng);
                            }
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

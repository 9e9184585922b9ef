//! Failure drills (`[[sim.faults]]`): faults injected around simulated drones, by both
//! `flockd sim` and `flockd fly` with `sim://` drones, so an operator can rehearse a link
//! cut or a mocap dropout before it happens for real.
//!
//! ```toml
//! [[sim.faults]]
//! kind = "link_cut"        # the drone is out of range (until_s absent: for good)
//! drone = "cf3"
//! from_s = 12.0
//!
//! [[sim.faults]]
//! kind = "loss_burst"      # every packet on the radio lost with this probability
//! radio = "radio0"
//! from_s = 20.0
//! until_s = 22.0
//! probability = 0.8
//!
//! [[sim.faults]]
//! kind = "link_latency"    # what is sent to cf3 arrives 80 ms later (radio = "...": every
//! drone = "cf3"            # drone of that radio, neither: every drone)
//! from_s = 25.0
//! until_s = 30.0
//! latency_ms = 80.0
//! ```
//!
//! Kinds: `link_cut` (drone, from_s, until_s?), `loss_burst` (radio, from_s, until_s,
//! probability), `mocap_outage` (drone, from_s, until_s?), `nan_poses` (drone, from_s,
//! until_s), `mocap_noise` (drone? — every body when absent, from_s, until_s, noise_m),
//! `link_latency` (drone? or radio?, from_s, until_s, latency_ms added to
//! `sim.link_latency_ms`; a drone's latency delays what is sent to it alone, a radio's also
//! its broadcasts).

use serde::{Deserialize, Serialize};

use super::{ConfigError, FlockdConfig};

/// One scheduled fault. Times are seconds since the start of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultDrill {
    LinkCut {
        drone: String,
        from_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    LossBurst {
        radio: String,
        from_s: f64,
        until_s: f64,
        probability: f64,
    },
    MocapOutage {
        drone: String,
        from_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    NanPoses {
        drone: String,
        from_s: f64,
        until_s: f64,
    },
    MocapNoise {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        drone: Option<String>,
        from_s: f64,
        until_s: f64,
        noise_m: f64,
    },
    LinkLatency {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        drone: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radio: Option<String>,
        from_s: f64,
        until_s: f64,
        latency_ms: f64,
    },
}

impl FaultDrill {
    /// The drone the fault names, if it names one.
    pub fn drone(&self) -> Option<&str> {
        match self {
            FaultDrill::LinkCut { drone, .. }
            | FaultDrill::MocapOutage { drone, .. }
            | FaultDrill::NanPoses { drone, .. } => Some(drone),
            FaultDrill::MocapNoise { drone, .. } | FaultDrill::LinkLatency { drone, .. } => {
                drone.as_deref()
            }
            FaultDrill::LossBurst { .. } => None,
        }
    }

    /// `(from_s, until_s)` of the fault.
    pub fn window(&self) -> (f64, Option<f64>) {
        match self {
            FaultDrill::LinkCut {
                from_s, until_s, ..
            }
            | FaultDrill::MocapOutage {
                from_s, until_s, ..
            } => (*from_s, *until_s),
            FaultDrill::LossBurst {
                from_s, until_s, ..
            }
            | FaultDrill::NanPoses {
                from_s, until_s, ..
            }
            | FaultDrill::MocapNoise {
                from_s, until_s, ..
            }
            | FaultDrill::LinkLatency {
                from_s, until_s, ..
            } => (*from_s, Some(*until_s)),
        }
    }
}

impl FlockdConfig {
    /// Every `[[sim.faults]]` entry names a configured drone or radio and has a sensible
    /// window and magnitude.
    pub(super) fn validate_fault_drills(&self) -> Result<(), ConfigError> {
        for (i, f) in self.sim.faults.iter().enumerate() {
            let key = |k: &str| format!("sim.faults[{i}].{k}");
            let drone = match f {
                FaultDrill::LinkCut { drone, .. }
                | FaultDrill::MocapOutage { drone, .. }
                | FaultDrill::NanPoses { drone, .. } => Some(drone),
                FaultDrill::MocapNoise { drone, .. } | FaultDrill::LinkLatency { drone, .. } => {
                    drone.as_ref()
                }
                FaultDrill::LossBurst { .. } => None,
            };
            if let Some(d) = drone {
                if !self.drones.iter().any(|x| &x.name == d) {
                    return Err(ConfigError::invalid(
                        key("drone"),
                        format!("no drone named `{d}`"),
                    ));
                }
            }
            if let FaultDrill::LossBurst { radio, .. } = f {
                if !self.radios.iter().any(|r| &r.name == radio) {
                    return Err(ConfigError::invalid(
                        key("radio"),
                        format!("no radio named `{radio}`"),
                    ));
                }
            }
            if let FaultDrill::LinkLatency { drone, radio, .. } = f {
                if drone.is_some() && radio.is_some() {
                    return Err(ConfigError::invalid(
                        key("radio"),
                        "give a drone or a radio, not both".to_string(),
                    ));
                }
                if let Some(radio) = radio {
                    if !self.radios.iter().any(|r| &r.name == radio) {
                        return Err(ConfigError::invalid(
                            key("radio"),
                            format!("no radio named `{radio}`"),
                        ));
                    }
                }
            }
            // Times and magnitudes are range-checked (`config::ranges`) before this.
            let (from, until) = f.window();
            if let Some(u) = until {
                if u <= from {
                    return Err(ConfigError::invalid(
                        key("until_s"),
                        format!("{u} s is not after from_s = {from} s"),
                    ));
                }
            }
        }
        Ok(())
    }
}

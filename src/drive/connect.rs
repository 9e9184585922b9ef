//! Link set-up before the first station step, shared by both drivers.
//!
//! [`connect_drones`] calls [`Transport::connect`] once for every configured drone on the
//! transport of its radio (`[[radios]]` index, as `FlockdConfig::links`
//! assigns it): the Crazyradio and the simulated radio run the safelink handshake there and
//! start the drone's link-loss clock. The drones of one radio connect one packet time
//! (1 / its budget) apart from `now` on, as a dongle would take them, so a radio with more
//! drones than its token bucket holds still hands each of them its handshake. A drone that does not answer (or whose radio reports
//! an error) is logged with `tracing::warn` and the run goes on: the station's own connect
//! phase decides what becomes of it. Connect outcomes are not station inputs, so they are
//! not recorded and `flockd replay` does not need them.

use std::time::Duration;

use crate::config::{ConfigError, FlockdConfig};
use crate::transport::{RadioAddress, Transport};

/// What became of one drone's connect.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConnectOutcome {
    /// `[[drones]]` index.
    pub drone: usize,
    /// `[[radios]]` index.
    pub radio: usize,
    pub address: RadioAddress,
    /// `Ok(true)`: answered; `Ok(false)`: no answer; `Err`: the radio's error.
    pub answered: Result<bool, String>,
}

impl ConnectOutcome {
    pub fn is_answered(&self) -> bool {
        matches!(self.answered, Ok(true))
    }
}

/// Connect every configured drone on its radio at `now`; see the module docs. `transports`
/// is indexed like `config.radios`. Errs only on a config whose drone URIs do not parse
/// (validation rejects those first).
pub fn connect_drones<T: Transport + ?Sized>(
    config: &FlockdConfig,
    transports: &mut [Box<T>],
    now: Duration,
) -> Result<Vec<ConnectOutcome>, ConfigError> {
    let links = config.links()?;
    let mut out = Vec::with_capacity(config.drones.len());
    let mut connected_on = vec![0u32; config.radios.len()];
    for (drone, (d, link)) in config.drones.iter().zip(&links.drones).enumerate() {
        let address = link.uri.address;
        let radio = link.radio;
        let at = match (connected_on.get_mut(radio), config.radios.get(radio)) {
            (Some(k), Some(rc)) if rc.budget_packets_per_s > 0.0 => {
                let gap = crate::model::saturating_secs(1.0 / rc.budget_packets_per_s);
                let at = now.saturating_add(gap.saturating_mul(*k));
                *k += 1;
                at
            }
            _ => now,
        };
        let answered = match transports.get_mut(radio) {
            Some(t) => t.connect(at, address).map_err(|e| e.to_string()),
            None => Err(format!("no transport for radios[{radio}]")),
        };
        match &answered {
            Ok(true) => {}
            Ok(false) => tracing::warn!(
                "drones[{drone}] ({}, {}): no answer to the link set-up on radios[{radio}]",
                d.name,
                d.uri
            ),
            Err(e) => tracing::warn!(
                "drones[{drone}] ({}, {}): link set-up on radios[{radio}] failed: {e}",
                d.name,
                d.uri
            ),
        }
        out.push(ConnectOutcome {
            drone,
            radio,
            address,
            answered,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::sim_world::{build_world, SimScope};
    use crate::transport::fault::Fault;

    #[test]
    fn every_simulated_drone_answers_except_a_cut_one() {
        let mut config = FlockdConfig::default_config().unwrap();
        config.drones.truncate(3);
        let swarm = build_world(&config, SimScope::EveryDrone).unwrap().unwrap();
        let cut = swarm.spec_of_drone(1).unwrap().address;
        let mut radios: Vec<Box<dyn Transport>> = config
            .radios
            .iter()
            .enumerate()
            .map(|(r, rc)| {
                let faults = vec![Fault::LinkCut {
                    address: cut,
                    from: Duration::ZERO,
                    until: None,
                }];
                Box::new(
                    swarm
                        .open_radio(&config, r, rc, faults, Vec::new())
                        .unwrap(),
                ) as Box<dyn Transport>
            })
            .collect();
        let outcomes = connect_drones(&config, &mut radios, Duration::ZERO).unwrap();
        let answered: Vec<bool> = outcomes.iter().map(ConnectOutcome::is_answered).collect();
        assert_eq!(answered, vec![true, false, true]);
        assert_eq!(outcomes[1].address, cut);
        // The handshake went over the radio: one exchange per answering drone at least.
        assert!(radios[0].stats().unicast_acked >= 2);
    }
}

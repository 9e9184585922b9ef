//! The swarm bus: how a station's messages reach the others.
//!
//! Contract for implementations: [`SwarmBus::publish`] sends one message to every other
//! station of the swarm, best effort (a message may be lost; it is never delivered twice
//! nor to its sender) and never blocks for long; [`SwarmBus::receive`] returns everything
//! received since the previous call, oldest first, without blocking, including
//! [`BusEvent::StationJoined`] / [`BusEvent::StationLeft`] when the transport can tell
//! (a transport that cannot is fine: stations also go stale by silence). Messages of one
//! sender arrive in their sending order.
//!
//! [`LoopbackHub`] is the in-process bus: one hub, one [`LoopbackEndpoint`] per station.
//! Delivery is immediate and lossless, in publish order, so a lock-step multi-station
//! simulation that steps its stations in a fixed order is deterministic. Dropping an
//! endpoint is the station disappearing: the others receive `StationLeft`.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

use crate::swarm::messages::SwarmMessage;

/// What a bus delivers.
#[derive(Debug, Clone, PartialEq)]
pub enum BusEvent {
    Message(SwarmMessage),
    StationJoined(String),
    StationLeft(String),
}

/// A bus failed to send or to open.
#[derive(Debug, thiserror::Error)]
pub enum SwarmBusError {
    #[error("swarm bus: cannot encode the {topic} message: {detail}")]
    Encode { topic: &'static str, detail: String },
    #[error("swarm bus: {detail}")]
    Transport { detail: String },
    #[error("swarm bus: this station's endpoint is closed")]
    Closed,
    #[error("swarm bus: {0}")]
    Config(String),
}

/// A station's connection to the rest of its swarm.
pub trait SwarmBus: Send {
    /// Sends to every other station of the swarm; best effort, never blocks for long.
    fn publish(&mut self, message: &SwarmMessage) -> Result<(), SwarmBusError>;
    /// Everything received since the last call, oldest first, never blocking.
    fn receive(&mut self) -> Vec<BusEvent>;
}

#[derive(Debug, Default)]
struct HubState {
    /// Open endpoints in joining order: (station, inbox).
    endpoints: Vec<(u64, String, VecDeque<BusEvent>)>,
    next_id: u64,
}

/// An in-process bus: hands out one endpoint per station.
#[derive(Debug, Clone, Default)]
pub struct LoopbackHub {
    state: Arc<Mutex<HubState>>,
}

/// One station's endpoint on a [`LoopbackHub`].
#[derive(Debug)]
pub struct LoopbackEndpoint {
    hub: Arc<Mutex<HubState>>,
    id: u64,
    station: String,
}

fn lock(state: &Mutex<HubState>) -> MutexGuard<'_, HubState> {
    // A panic elsewhere while holding the lock leaves queues that are still consistent.
    state
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl LoopbackHub {
    pub fn new() -> Self {
        Self::default()
    }

    /// A new endpoint for `station`. Open endpoints receive `StationJoined(station)`; the new
    /// one receives `StationJoined` for every open endpoint, in joining order.
    pub fn endpoint(&self, station: &str) -> LoopbackEndpoint {
        let mut state = lock(&self.state);
        let id = state.next_id;
        state.next_id += 1;
        let mut inbox = VecDeque::new();
        for (_, other, their_inbox) in state.endpoints.iter_mut() {
            their_inbox.push_back(BusEvent::StationJoined(station.to_string()));
            inbox.push_back(BusEvent::StationJoined(other.clone()));
        }
        state.endpoints.push((id, station.to_string(), inbox));
        LoopbackEndpoint {
            hub: Arc::clone(&self.state),
            id,
            station: station.to_string(),
        }
    }

    /// Stations with an open endpoint, in joining order.
    pub fn stations(&self) -> Vec<String> {
        lock(&self.state)
            .endpoints
            .iter()
            .map(|(_, name, _)| name.clone())
            .collect()
    }
}

impl LoopbackEndpoint {
    /// The station this endpoint belongs to.
    pub fn station(&self) -> &str {
        &self.station
    }
}

impl SwarmBus for LoopbackEndpoint {
    fn publish(&mut self, message: &SwarmMessage) -> Result<(), SwarmBusError> {
        let mut state = lock(&self.hub);
        if !state.endpoints.iter().any(|(id, _, _)| *id == self.id) {
            return Err(SwarmBusError::Closed);
        }
        for (id, _, inbox) in state.endpoints.iter_mut() {
            if *id != self.id {
                inbox.push_back(BusEvent::Message(message.clone()));
            }
        }
        Ok(())
    }

    fn receive(&mut self) -> Vec<BusEvent> {
        let mut state = lock(&self.hub);
        state
            .endpoints
            .iter_mut()
            .find(|(id, _, _)| *id == self.id)
            .map(|(_, _, inbox)| inbox.drain(..).collect())
            .unwrap_or_default()
    }
}

impl Drop for LoopbackEndpoint {
    fn drop(&mut self) {
        let mut state = lock(&self.hub);
        state.endpoints.retain(|(id, _, _)| *id != self.id);
        for (_, _, inbox) in state.endpoints.iter_mut() {
            inbox.push_back(BusEvent::StationLeft(self.station.clone()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::swarm::messages::{SwarmBody, SwarmCommand};

    fn command(station: &str, seq: u64) -> SwarmMessage {
        SwarmMessage {
            swarm: "lab".into(),
            station: station.into(),
            sent_at: seq as f64,
            seq,
            body: SwarmBody::Command {
                command: SwarmCommand::Land,
                reason: "test".into(),
            },
        }
    }

    #[test]
    fn loopback_delivers_to_every_other_station_in_order() {
        let hub = LoopbackHub::new();
        let mut a = hub.endpoint("a");
        let mut b = hub.endpoint("b");
        let mut c = hub.endpoint("c");
        assert_eq!(
            a.receive(),
            vec![
                BusEvent::StationJoined("b".into()),
                BusEvent::StationJoined("c".into())
            ]
        );
        assert_eq!(
            b.receive(),
            vec![
                BusEvent::StationJoined("a".into()),
                BusEvent::StationJoined("c".into())
            ]
        );
        c.receive();
        a.publish(&command("a", 0)).unwrap();
        a.publish(&command("a", 1)).unwrap();
        b.publish(&command("b", 0)).unwrap();
        assert!(a
            .receive()
            .iter()
            .all(|e| *e == BusEvent::Message(command("b", 0))));
        assert_eq!(
            c.receive(),
            vec![
                BusEvent::Message(command("a", 0)),
                BusEvent::Message(command("a", 1)),
                BusEvent::Message(command("b", 0)),
            ]
        );
        assert!(c.receive().is_empty());
        assert_eq!(hub.stations(), vec!["a", "b", "c"]);
    }

    #[test]
    fn a_dropped_endpoint_is_a_station_that_left() {
        let hub = LoopbackHub::new();
        let mut a = hub.endpoint("a");
        let b = hub.endpoint("b");
        a.receive();
        drop(b);
        assert_eq!(a.receive(), vec![BusEvent::StationLeft("b".into())]);
        a.publish(&command("a", 0)).unwrap();
        assert_eq!(hub.stations(), vec!["a"]);
    }
}

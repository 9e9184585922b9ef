//! VRPN connection state after the cookie exchange. Pure.
//!
//! Contract: ids are per connection and per direction. The server describes its senders
//! (one per tracker, e.g. `cf1`) and message types (e.g. `vrpn_Tracker Pos_Quat`) with
//! system messages −1/−2; a data message is interpreted only once both its sender and type
//! are described. Reports from trackers not asked for are ignored. What the client says
//! first ([`client_greeting`]) mirrors a `vrpn_Tracker_Remote`: its UDP description (when
//! reports should come by UDP), then a description of each tracker it listens to and of the
//! Pos_Quat type, all on the reliable (TCP) channel.
//!
//! The server's own senders are those it describes before its first type description (a
//! VRPN server describes all its senders, then all its types, right after the cookie;
//! senders described later include the names a client described to it, which a real
//! server registers and echoes back). Data messages do not end that list: a UDP report can
//! overtake the descriptions still on their way by TCP (and is ignored, its sender and type
//! being unknown yet). A real server keeps every name a client described as one of its
//! senders for as long as it runs, so a name some earlier client asked for is listed by
//! it (and not reported here) until the server restarts. [`Session::take_missing_trackers`] reports,
//! once per connection, the configured trackers that are not among them.

use std::collections::{HashMap, HashSet};
use std::fmt;
use std::time::Duration;

use super::wire::{
    self, emit_description, emit_message, emit_udp_description, Message, PosQuat, VrpnTime,
    VrpnWireError, DISCONNECT_MESSAGE, SENDER_DESCRIPTION, TRACKER_POS_QUAT, TYPE_DESCRIPTION,
};
use crate::mocap::pipeline::RawFrame;
use crate::mocap::{BodySample, MocapFrame};
use crate::model::{Quat, Vec3};
use nalgebra::Quaternion;

/// What a message meant.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    Report {
        tracker: String,
        time: VrpnTime,
        report: PosQuat,
    },
    /// The server closes the connection.
    Disconnect,
}

/// Configured trackers the server did not announce, with the names it did announce.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MissingTrackers {
    pub missing: Vec<String>,
    pub server_senders: Vec<String>,
}

/// Longest list of server senders an error message shows.
const SHOWN_SENDERS: usize = 32;

impl fmt::Display for MissingTrackers {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<String> = self.missing.iter().map(|n| format!("{n:?}")).collect();
        let noun = if names.len() == 1 {
            "tracker"
        } else {
            "trackers"
        };
        write!(
            f,
            "{noun} {} not among the server's senders: ",
            names.join(", ")
        )?;
        if self.server_senders.is_empty() {
            return write!(f, "(none)");
        }
        let shown = &self.server_senders[..self.server_senders.len().min(SHOWN_SENDERS)];
        write!(f, "{}", shown.join(", "))?;
        match self.server_senders.len() - shown.len() {
            0 => Ok(()),
            more => write!(f, " and {more} more"),
        }
    }
}

/// Remote id tables for one connection.
#[derive(Debug, Clone, Default)]
pub struct Session {
    senders: HashMap<i32, String>,
    types: HashMap<i32, String>,
    /// Configured trackers, in configuration order.
    wanted: Vec<String>,
    wanted_set: HashSet<String>,
    /// The server's own senders, in the order described (see module docs).
    announced: Vec<String>,
    /// The server has described something other than a sender: `announced` is complete.
    announcement_done: bool,
    /// `take_missing_trackers` has answered.
    missing_reported: bool,
}

impl Session {
    pub fn new<'a>(trackers: impl IntoIterator<Item = &'a str>) -> Self {
        let wanted: Vec<String> = trackers.into_iter().map(str::to_string).collect();
        Self {
            wanted_set: wanted.iter().cloned().collect(),
            wanted,
            ..Self::default()
        }
    }

    /// Once the server's sender announcement is complete: the configured trackers it does
    /// not have (`Some` at most once per session, and only when one is missing).
    pub fn take_missing_trackers(&mut self) -> Option<MissingTrackers> {
        if !self.announcement_done || self.missing_reported {
            return None;
        }
        self.missing_reported = true;
        let missing: Vec<String> = self
            .wanted
            .iter()
            .filter(|w| !self.announced.contains(w))
            .cloned()
            .collect();
        (!missing.is_empty()).then(|| MissingTrackers {
            missing,
            server_senders: self.announced.clone(),
        })
    }

    /// Interpret one message from the server.
    pub fn handle(&mut self, m: &Message) -> Result<Option<SessionEvent>, VrpnWireError> {
        if m.message_type == TYPE_DESCRIPTION {
            self.announcement_done = true;
        }
        match m.message_type {
            SENDER_DESCRIPTION => {
                let name = wire::parse_description("sender", &m.body)?;
                if !self.announcement_done && !self.announced.contains(&name) {
                    self.announced.push(name.clone());
                }
                self.senders.insert(m.sender, name);
                Ok(None)
            }
            TYPE_DESCRIPTION => {
                let name = wire::parse_description("type", &m.body)?;
                self.types.insert(m.sender, name);
                Ok(None)
            }
            DISCONNECT_MESSAGE => Ok(Some(SessionEvent::Disconnect)),
            t if t < 0 => Ok(None),
            t => {
                let (Some(sender), Some(kind)) = (self.senders.get(&m.sender), self.types.get(&t))
                else {
                    return Ok(None);
                };
                if kind != TRACKER_POS_QUAT || !self.wanted_set.contains(sender) {
                    return Ok(None);
                }
                let report = wire::parse_pos_quat(&m.body)?;
                Ok(Some(SessionEvent::Report {
                    tracker: sender.clone(),
                    time: m.time,
                    report,
                }))
            }
        }
    }
}

/// The client's first messages after the cookie (see module docs). `udp` is the address
/// and port the server should send reports to.
pub fn client_greeting<'a>(
    trackers: impl IntoIterator<Item = &'a str>,
    udp: Option<(&str, u16)>,
    now: VrpnTime,
) -> Vec<u8> {
    let mut out = Vec::new();
    if let Some((address, port)) = udp {
        emit_message(
            &mut out,
            &Message {
                time: now,
                sender: i32::from(port),
                message_type: wire::UDP_DESCRIPTION,
                body: emit_udp_description(address),
            },
        );
    }
    for (id, name) in trackers.into_iter().enumerate() {
        emit_message(
            &mut out,
            &Message {
                time: now,
                sender: id as i32,
                message_type: SENDER_DESCRIPTION,
                body: emit_description(name),
            },
        );
    }
    emit_message(
        &mut out,
        &Message {
            time: now,
            sender: 0,
            message_type: TYPE_DESCRIPTION,
            body: emit_description(TRACKER_POS_QUAT),
        },
    );
    out
}

/// One tracker report as a one-body frame (VRPN reports each body on its own, with its own
/// timestamp). Sensor 0 is named after the tracker; sensor `k > 0` as `tracker:k`.
pub fn report_to_frame(
    tracker: &str,
    time: VrpnTime,
    report: &PosQuat,
    frame_number: u64,
    received_at: Duration,
) -> RawFrame {
    let name = if report.sensor == 0 {
        tracker.to_string()
    } else {
        format!("{tracker}:{}", report.sensor)
    };
    let [x, y, z, w] = report.quaternion;
    RawFrame {
        frame: MocapFrame {
            frame_number,
            source_time_s: Some(time.as_secs_f64()),
            received_at,
            bodies: vec![BodySample {
                name,
                id: Some(report.sensor),
                position: Vec3::from(report.position),
                orientation: Some(Quat::new_unchecked(Quaternion::new(w, x, y, z))),
                tracked: true,
            }],
        },
        system_latency_s: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn describe(kind: i32, id: i32, name: &str) -> Message {
        Message {
            time: VrpnTime::default(),
            sender: id,
            message_type: kind,
            body: emit_description(name),
        }
    }

    #[test]
    fn reports_need_both_descriptions_and_a_wanted_tracker() {
        let mut s = Session::new(["cf1"]);
        let report = PosQuat {
            sensor: 0,
            position: [1.0, 2.0, 3.0],
            quaternion: [0.0, 0.0, 0.0, 1.0],
        };
        let data = |sender| Message {
            time: VrpnTime {
                sec: 10,
                usec: 500_000,
            },
            sender,
            message_type: 4,
            body: wire::emit_pos_quat(&report),
        };
        assert_eq!(s.handle(&data(7)), Ok(None), "nothing described yet");
        s.handle(&describe(SENDER_DESCRIPTION, 7, "cf1")).unwrap();
        s.handle(&describe(SENDER_DESCRIPTION, 8, "cf9")).unwrap();
        assert_eq!(s.handle(&data(7)), Ok(None), "type not described yet");
        s.handle(&describe(TYPE_DESCRIPTION, 4, TRACKER_POS_QUAT))
            .unwrap();
        let Some(SessionEvent::Report { tracker, time, .. }) = s.handle(&data(7)).unwrap() else {
            panic!("expected a report");
        };
        assert_eq!((tracker.as_str(), time.as_secs_f64()), ("cf1", 10.5));
        assert_eq!(s.handle(&data(8)), Ok(None), "cf9 was not asked for");
    }

    #[test]
    fn trackers_the_server_did_not_announce_are_named_once() {
        let mut s = Session::new(["cf1", "cf7", "cf8"]);
        for (id, name) in [(0, "cf1"), (1, "cf2")] {
            s.handle(&describe(SENDER_DESCRIPTION, id, name)).unwrap();
        }
        assert_eq!(s.take_missing_trackers(), None, "announcement not over yet");
        s.handle(&describe(wire::UDP_DESCRIPTION, 4000, "127.0.0.1"))
            .unwrap();
        assert_eq!(
            s.take_missing_trackers(),
            None,
            "a UDP description is no end"
        );
        let early_report = Message {
            time: VrpnTime::default(),
            sender: 0,
            message_type: 4,
            body: vec![0; 64],
        };
        assert_eq!(
            s.handle(&early_report),
            Ok(None),
            "sender and type unknown yet"
        );
        assert_eq!(s.take_missing_trackers(), None, "a report is no end");
        s.handle(&describe(TYPE_DESCRIPTION, 0, TRACKER_POS_QUAT))
            .unwrap();
        // The echo of the client's own description of cf7 comes later: not the server's.
        s.handle(&describe(SENDER_DESCRIPTION, 2, "cf7")).unwrap();
        let missing = s.take_missing_trackers().expect("cf7 and cf8 are missing");
        assert_eq!(missing.missing, vec!["cf7", "cf8"]);
        assert_eq!(
            missing.to_string(),
            "trackers \"cf7\", \"cf8\" not among the server's senders: cf1, cf2"
        );
        assert_eq!(s.take_missing_trackers(), None, "reported once");

        let mut all_there = Session::new(["cf2"]);
        all_there
            .handle(&describe(SENDER_DESCRIPTION, 0, "cf2"))
            .unwrap();
        all_there
            .handle(&describe(TYPE_DESCRIPTION, 0, TRACKER_POS_QUAT))
            .unwrap();
        assert_eq!(all_there.take_missing_trackers(), None);

        let many = MissingTrackers {
            missing: vec!["x".into()],
            server_senders: (0..40).map(|i| format!("t{i}")).collect(),
        };
        assert!(many.to_string().ends_with("t31 and 8 more"), "{many}");
        let none = MissingTrackers {
            missing: vec!["x".into()],
            server_senders: vec![],
        };
        assert!(none.to_string().ends_with("senders: (none)"), "{none}");
    }

    #[test]
    fn greeting_starts_with_the_udp_description() {
        let g = client_greeting(
            ["cf1", "cf2"],
            Some(("127.0.0.1", 40000)),
            VrpnTime::default(),
        );
        let msgs = wire::parse_datagram(&g).unwrap();
        assert_eq!(msgs.len(), 4);
        assert_eq!(msgs[0].message_type, wire::UDP_DESCRIPTION);
        assert_eq!(msgs[0].sender, 40000);
        assert_eq!(
            wire::parse_udp_description(&msgs[0].body).unwrap(),
            "127.0.0.1"
        );
        assert_eq!(
            wire::parse_description("sender", &msgs[2].body).unwrap(),
            "cf2"
        );
    }

    #[test]
    fn report_becomes_a_one_body_frame() {
        let r = PosQuat {
            sensor: 2,
            position: [0.1, 0.2, 0.3],
            quaternion: [0.0, 0.0, 1.0, 0.0],
        };
        let f = report_to_frame("cf1", VrpnTime { sec: 1, usec: 0 }, &r, 9, Duration::ZERO);
        assert_eq!(f.frame.bodies[0].name, "cf1:2");
        assert_eq!(f.frame.source_time_s, Some(1.0));
        let q = f.frame.bodies[0].orientation.unwrap();
        assert_eq!((q.w, q.k), (0.0, 1.0));
    }
}

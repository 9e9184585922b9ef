//! From decoded frames to frames the planner may see. Pure (time is an argument).
//!
//! Contract: [`Pipeline::process`] takes one frame as a decoder produced it (system frame,
//! system units, system names) and returns it mapped ([`BodyMap`]), converted
//! ([`FrameConversion`]) and validated ([`Validator`]): only accepted bodies remain, and a
//! frame with none left is not passed on. Every sample is counted in
//! [`SourceStatistics`]: accepted, dropped by reason, unmapped. Per-body rate comes from the
//! source timestamps when the system sends them (else from arrival times); the latency
//! estimate is the system's own reported latency (NatNet: camera mid-exposure → transmit)
//! plus the transport delay above the fastest seen, smoothed.

use std::collections::BTreeMap;
use std::time::Duration;

use super::config::{BodyMapping, FrameConfig, ValidationConfig};
use super::frame_convert::{FrameConversion, SystemFrameDefaults};
use super::mapping::BodyMap;
use super::validate::{DropCounts, Validator};
use super::{MocapError, MocapFrame};
use crate::model::Vec3;

/// A frame as a decoder produced it, before mapping, conversion and validation.
#[derive(Debug, Clone, PartialEq)]
pub struct RawFrame {
    pub frame: MocapFrame,
    /// Latency the system itself reports for this frame (exposure → transmit), seconds.
    pub system_latency_s: Option<f64>,
}

/// Counters and last values for one body (flockd's name).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct BodyStatistics {
    pub accepted: u64,
    pub dropped: DropCounts,
    pub last_position: Option<Vec3>,
    /// When the last accepted sample arrived (since run start).
    pub last_accepted_at: Option<Duration>,
    /// Accepted samples per second, smoothed.
    pub rate_hz: Option<f64>,
    /// Estimated exposure → arrival latency, seconds, smoothed (see module docs).
    pub latency_s: Option<f64>,
    #[serde(skip)]
    last_time_s: Option<f64>,
    #[serde(skip)]
    mean_interval_s: Option<f64>,
}

/// Counters for one source.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct SourceStatistics {
    /// Frames handed over by the decoder.
    pub frames: u64,
    /// Datagrams/packets that did not decode.
    pub malformed: u64,
    /// Frames the socket thread had to drop because nobody polled.
    pub overflowed: u64,
    /// Samples of bodies the mapping does not list.
    pub unmapped_samples: u64,
    /// Every link of the source is connected (see `links`).
    pub connected: bool,
    /// Successful (re)connections, all links together.
    pub connects: u64,
    /// The most recent current problem of any link (each link's own clears when it
    /// reconnects); `None` when no link has one.
    pub last_error: Option<String>,
    /// Per connection (VRPN: one per server; NatNet and Qualisys: one).
    pub links: Vec<LinkStatistics>,
    pub bodies: BTreeMap<String, BodyStatistics>,
}

/// One connection of a source.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct LinkStatistics {
    /// The peer, e.g. `192.168.1.10:3883`.
    pub name: String,
    pub connected: bool,
    /// Successful (re)connections of this link.
    pub connects: u64,
    /// The link's current problem (a lost connection, a malformed datagram, a warning such
    /// as a tracker the server does not have); cleared when the link (re)connects.
    pub last_error: Option<String>,
    /// Why the link last went down (kept across reconnects).
    pub last_disconnect: Option<String>,
}

const SMOOTHING: f64 = 0.1;

fn smooth(old: Option<f64>, new: f64) -> f64 {
    match old {
        Some(o) => o + SMOOTHING * (new - o),
        None => new,
    }
}

/// Mapping, conversion, validation and statistics for one source.
#[derive(Debug, Clone)]
pub struct Pipeline {
    map: BodyMap,
    conversion: FrameConversion,
    validator: Validator,
    stats: SourceStatistics,
}

impl Pipeline {
    pub fn new(
        source_name: &str,
        bodies: &[BodyMapping],
        frame: &FrameConfig,
        defaults: SystemFrameDefaults,
        validation: &ValidationConfig,
    ) -> Result<Self, MocapError> {
        let config_error = |detail: String| MocapError::Config {
            source_name: source_name.to_string(),
            detail,
        };
        let map = BodyMap::new(bodies).map_err(|e| config_error(e.to_string()))?;
        let conversion = FrameConversion::from_config(frame, defaults)
            .map_err(|e| config_error(e.to_string()))?;
        let v = validation;
        for (key, value) in [
            ("max_speed_m_s", v.max_speed_m_s),
            ("jump_margin_m", v.jump_margin_m),
            ("reacquire_after_ms", v.reacquire_after_ms),
            ("max_age_ms", v.max_age_ms),
            ("quaternion_norm_tolerance", v.quaternion_norm_tolerance),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(config_error(format!(
                    "mocap.validation.{key}: {value} must be a positive number"
                )));
            }
        }
        let mut stats = SourceStatistics::default();
        for name in map.names() {
            stats
                .bodies
                .insert(name.to_string(), BodyStatistics::default());
        }
        Ok(Self {
            map,
            conversion,
            validator: Validator::new(validation.clone()),
            stats,
        })
    }

    pub fn statistics(&self) -> &SourceStatistics {
        &self.stats
    }

    pub fn statistics_mut(&mut self) -> &mut SourceStatistics {
        &mut self.stats
    }

    /// Map, convert and validate one frame (see module docs). `now` is the poll time.
    pub fn process(&mut self, raw: RawFrame, now: Duration) -> Option<MocapFrame> {
        self.stats.frames += 1;
        let RawFrame {
            mut frame,
            system_latency_s,
        } = raw;
        let received_at = frame.received_at;
        let source_time_s = frame.source_time_s;
        let mut accepted = Vec::with_capacity(frame.bodies.len());
        for mut body in frame.bodies.drain(..) {
            let Some(name) = self.map.resolve(&body.name, body.id).map(str::to_string) else {
                self.stats.unmapped_samples += 1;
                continue;
            };
            body.name = name.clone();
            body.position = self.conversion.position(body.position);
            body.orientation = body.orientation.map(|q| self.conversion.orientation(q));
            let verdict = self
                .validator
                .check(&name, &mut body, source_time_s, received_at, now);
            let stats = self.stats.bodies.entry(name.clone()).or_default();
            match verdict {
                Ok(()) => {
                    // Measured after the check, which may have reset the body's baseline.
                    let excess = self
                        .validator
                        .excess_delay_s(&name, source_time_s, received_at);
                    stats.accepted += 1;
                    stats.last_position = Some(body.position);
                    stats.last_accepted_at = Some(received_at);
                    let t = source_time_s.unwrap_or(received_at.as_secs_f64());
                    if let Some(last) = stats.last_time_s {
                        let interval = t - last;
                        if interval > 0.0 {
                            let mean = smooth(stats.mean_interval_s, interval);
                            stats.mean_interval_s = Some(mean);
                            stats.rate_hz = Some(1.0 / mean);
                        }
                    }
                    stats.last_time_s = Some(t);
                    if system_latency_s.is_some() || excess.is_some() {
                        let latency = system_latency_s.unwrap_or(0.0) + excess.unwrap_or(0.0);
                        stats.latency_s = Some(smooth(stats.latency_s, latency));
                    }
                    accepted.push(body);
                }
                Err(rejection) => stats.dropped.record(&rejection),
            }
        }
        if accepted.is_empty() {
            return None;
        }
        frame.bodies = accepted;
        Some(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mocap::config::{LengthUnit, UpAxis};
    use crate::mocap::BodySample;
    use crate::model::Quat;

    fn pipeline(bodies: &[BodyMapping]) -> Pipeline {
        Pipeline::new(
            "test",
            bodies,
            &FrameConfig::default(),
            SystemFrameDefaults {
                up_axis: UpAxis::Y,
                units: LengthUnit::M,
            },
            &ValidationConfig::default(),
        )
        .unwrap()
    }

    fn raw(n: u64, t: f64, bodies: Vec<BodySample>) -> RawFrame {
        RawFrame {
            frame: MocapFrame {
                frame_number: n,
                source_time_s: Some(t),
                received_at: crate::model::saturating_secs(t),
                bodies,
            },
            system_latency_s: Some(0.004),
        }
    }

    fn body(name: &str, id: i32, p: [f64; 3]) -> BodySample {
        BodySample {
            name: name.into(),
            id: Some(id),
            position: Vec3::from(p),
            orientation: Some(Quat::identity()),
            tracked: true,
        }
    }

    #[test]
    fn maps_converts_and_counts() {
        let mut p = pipeline(&[BodyMapping {
            name: "cf1".into(),
            id: Some(3),
            rigid_body: None,
        }]);
        let mut out = Vec::new();
        for i in 0..10u64 {
            let t = i as f64 * 0.01;
            let f = raw(
                i,
                t,
                vec![body("RB3", 3, [0.0, 1.0, -2.0]), body("RB4", 4, [0.0; 3])],
            );
            out.extend(p.process(f, crate::model::saturating_secs(t)));
        }
        assert_eq!(out.len(), 10);
        let b = &out[9].bodies[0];
        assert_eq!(b.name, "cf1");
        assert!((b.position - Vec3::new(0.0, 2.0, 1.0)).norm() < 1e-12);
        let s = p.statistics();
        assert_eq!(s.unmapped_samples, 10);
        let cf1 = &s.bodies["cf1"];
        assert_eq!(cf1.accepted, 10);
        assert!((cf1.rate_hz.unwrap() - 100.0).abs() < 1e-6);
        assert!((cf1.latency_s.unwrap() - 0.004).abs() < 1e-9);
    }

    #[test]
    fn a_frame_with_only_rejected_bodies_is_not_passed_on() {
        let mut p = pipeline(&[]);
        let mut b = body("cf1", 1, [0.0; 3]);
        b.position.x = f64::NAN;
        assert!(p.process(raw(0, 0.0, vec![b]), Duration::ZERO).is_none());
        assert_eq!(p.statistics().bodies["cf1"].dropped.non_finite, 1);
        assert_eq!(p.statistics().frames, 1);
    }

    #[test]
    fn bad_validation_thresholds_name_the_key() {
        let v = ValidationConfig {
            max_age_ms: -1.0,
            ..ValidationConfig::default()
        };
        let e = Pipeline::new(
            "natnet",
            &[],
            &FrameConfig::default(),
            SystemFrameDefaults {
                up_axis: UpAxis::Z,
                units: LengthUnit::M,
            },
            &v,
        )
        .unwrap_err();
        assert!(e.to_string().contains("mocap.validation.max_age_ms"), "{e}");
    }
}

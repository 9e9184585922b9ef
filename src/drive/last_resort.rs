//! The real-time driver's last resort: land every drone without the station core.
//!
//! When the core fails in flight (a panic inside `Station::step`, or in the exchange around
//! it), nothing may be left flying. [`land_everyone`] uses only the transports and the
//! packet codec, never the core's state:
//!
//! 1. every [`REPEAT_PERIOD`], on every radio: broadcast "notify setpoint stop" (hands the
//!    drones from streamed setpoints to their high-level commander) and the supervisor's
//!    e-stop keep-alive when the flight uses it (else the firmware's watchdog would cut the
//!    motors in the air after 1 s); during the first `command_repeats` periods also a
//!    high-level land to z = 0 over the configured land duration. Broadcasts are not acked,
//!    so they are repeated, and paced so they fit the radio's packet budget; the land is not
//!    repeated for longer because every land restarts the firmware's landing trajectory
//!    from rest. This goes on until the last land plus the land duration plus
//!    [`LAND_MARGIN`]; mocap frames keep being recorded;
//! 2. broadcast the emergency stop, `command_repeats` times: motors off, locked until reboot.
//!
//! It blocks the calling thread for the land duration plus the margin (wall time: it is an
//! edge, not the core) and records every packet it sends.

use std::time::{Duration, Instant};

use super::exchange::{Edges, RecordItem};
use crate::config::FlockdConfig;
use crate::model::saturating_secs;
use crate::station::intent::Intent;
use crate::station::packets;

/// Extra time after the land duration before the emergency stop.
pub const LAND_MARGIN: Duration = Duration::from_secs(2);
/// How often the land (and the keep-alive) is broadcast again while the drones descend.
pub const REPEAT_PERIOD: Duration = Duration::from_millis(50);

/// What the last resort sent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LastResortReport {
    pub land_broadcasts: u64,
    pub keepalive_broadcasts: u64,
    pub estop_broadcasts: u64,
}

/// Land every drone, then stop its motors. See the module docs.
pub fn land_everyone(edges: &mut Edges, config: &FlockdConfig, start: Instant) -> LastResortReport {
    let flight = &config.flight;
    let land_s = if flight.land_duration_s.is_finite() {
        flight.land_duration_s.clamp(0.5, 60.0)
    } else {
        3.0
    };
    let encode = |intent: &Intent| packets::encode(intent).ok();
    let notify_stop = encode(&Intent::NotifySetpointStop);
    let land = encode(&Intent::Land {
        height: 0.0,
        yaw: flight.yaw_rad as f32,
        duration_s: land_s as f32,
    });
    let keepalive = encode(&Intent::EstopKeepAlive).filter(|_| config.failsafe.estop_watchdog);
    let estop = encode(&Intent::EmergencyStop);
    let repeats = flight.command_repeats.clamp(1, 50);
    let mut report = LastResortReport::default();

    let mut lands_left = repeats;
    let mut until = start
        .elapsed()
        .saturating_add(saturating_secs(land_s))
        .saturating_add(LAND_MARGIN);
    loop {
        let now = start.elapsed();
        if now >= until {
            break;
        }
        if let Some(b) = &notify_stop {
            edges.broadcast(now, b);
        }
        if let Some(b) = land.as_ref().filter(|_| lands_left > 0) {
            edges.broadcast(now, b);
            report.land_broadcasts += 1;
            lands_left -= 1;
            until = now
                .saturating_add(saturating_secs(land_s))
                .saturating_add(LAND_MARGIN);
        }
        if let Some(b) = &keepalive {
            edges.broadcast(now, b);
            report.keepalive_broadcasts += 1;
        }
        if let Ok(frames) = edges.poll_mocap(now) {
            for f in frames {
                edges.record(RecordItem::Frame(now, f));
            }
        }
        std::thread::sleep(REPEAT_PERIOD.min(until - now));
    }
    for _ in 0..repeats {
        if let Some(b) = &estop {
            edges.broadcast(start.elapsed(), b);
            report.estop_broadcasts += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    report
}

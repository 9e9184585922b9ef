//! Mocap source configuration (the `[mocap]` table of a flockd config).
//!
//! `kind` selects the system: `sim` (built by the driver from the simulated world),
//! `natnet` (OptiTrack Motive), `vrpn` (Vicon Tracker, Motive, NOKOV, any VRPN server) or
//! `qualisys` (QTM). Every real system shares three sub-tables:
//!
//! - `[[mocap.bodies]]`: rigid body ↔ flockd body-name mapping (see [`BodyMapping`]). When the
//!   list is empty every body passes under the name the system gives it; when it is not, only
//!   mapped bodies pass and the others are counted as unmapped.
//! - `[mocap.frame]`: axes, units and offset that turn the system's frame into flockd's world
//!   frame (metres, z up). Defaults per system: NatNet y-up metres, VRPN z-up metres,
//!   Qualisys z-up millimetres.
//! - `[mocap.validation]`: thresholds for dropping NaN, jumping and stale samples.
//!
//! ```toml
//! [mocap]
//! kind = "natnet"
//! server = "192.168.1.10"
//!
//! [[mocap.bodies]]
//! name = "cf1"        # the drone's mocap name in `drones`
//! id = 1              # Motive streaming id (or `rigid_body = "Crazyflie1"`)
//! ```

use std::net::Ipv4Addr;

use serde::{Deserialize, Serialize};

/// Which mocap system to read and how. `kind` selects the variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MocapConfig {
    /// Frames generated from the simulated world's true states.
    Sim(SimMocapConfig),
    /// OptiTrack Motive over NatNet (3.0–4.1, i.e. Motive 2.x–3.x).
    Natnet(NatnetConfig),
    /// A VRPN server's `vrpn_Tracker`s, one tracker per rigid body.
    Vrpn(VrpnConfig),
    /// Qualisys Track Manager over its real-time protocol (1.22–1.28).
    Qualisys(QualisysConfig),
}

impl Default for MocapConfig {
    fn default() -> Self {
        MocapConfig::Sim(SimMocapConfig::default())
    }
}

impl MocapConfig {
    /// The `kind` string of this variant (as written in the config).
    pub fn kind(&self) -> &'static str {
        match self {
            MocapConfig::Sim(_) => "sim",
            MocapConfig::Natnet(_) => "natnet",
            MocapConfig::Vrpn(_) => "vrpn",
            MocapConfig::Qualisys(_) => "qualisys",
        }
    }
}

pub use crate::sim::motion_capture::{SimMocapConfig, SimMocapOutage};

/// How the NatNet data stream reaches us.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NatnetTransport {
    /// Whatever the server announces in SERVERINFO.
    #[default]
    Auto,
    /// Frames arrive on the command socket (Motive "Transmission Type: Unicast").
    Unicast,
    /// Frames arrive on the multicast group (Motive's default, 239.255.42.99:1511).
    Multicast,
}

/// OptiTrack Motive over NatNet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NatnetConfig {
    /// IPv4 address of the Motive host.
    pub server: Ipv4Addr,
    /// Motive's command port.
    #[serde(default = "default_natnet_command_port")]
    pub command_port: u16,
    /// Local interface to bind the command socket to and join the multicast group on.
    /// `0.0.0.0` lets the OS choose (wrong on multi-homed hosts: set it to the mocap NIC).
    #[serde(default = "unspecified_ipv4")]
    pub local_address: Ipv4Addr,
    #[serde(default)]
    pub transport: NatnetTransport,
    /// Override the multicast group SERVERINFO announces.
    #[serde(default)]
    pub multicast_group: Option<Ipv4Addr>,
    /// Override the data port SERVERINFO announces.
    #[serde(default)]
    pub data_port: Option<u16>,
    #[serde(default)]
    pub bodies: Vec<BodyMapping>,
    #[serde(default)]
    pub frame: FrameConfig,
    #[serde(default)]
    pub validation: ValidationConfig,
}

fn default_natnet_command_port() -> u16 {
    1510
}

fn unspecified_ipv4() -> Ipv4Addr {
    Ipv4Addr::UNSPECIFIED
}

/// Where VRPN tracker reports travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VrpnTransport {
    /// Handshake on TCP, reports on UDP (VRPN's low-latency channel).
    #[default]
    Udp,
    /// Everything on the TCP connection.
    Tcp,
}

/// VRPN trackers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VrpnConfig {
    /// Tracker names, `name@host[:port]` or plain `name` (then `server` is the host).
    /// Trackers on the same server share one connection.
    pub trackers: Vec<String>,
    /// Default `host[:port]` for trackers given without `@host` (port defaults to 3883).
    #[serde(default)]
    pub server: Option<String>,
    #[serde(default)]
    pub transport: VrpnTransport,
    /// Delay between reconnection attempts after the server went away, ms.
    #[serde(default = "default_reconnect_ms")]
    pub reconnect_interval_ms: u64,
    #[serde(default)]
    pub bodies: Vec<BodyMapping>,
    #[serde(default)]
    pub frame: FrameConfig,
    #[serde(default)]
    pub validation: ValidationConfig,
}

fn default_reconnect_ms() -> u64 {
    1000
}

/// Qualisys Track Manager.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QualisysConfig {
    /// Host name or address of the QTM machine.
    pub server: String,
    /// QTM's base port (the little-endian RT listener is `base_port + 1`).
    #[serde(default = "default_qtm_base_port")]
    pub base_port: u16,
    /// Stream frames over UDP to this local port (0 = any) instead of the TCP connection.
    #[serde(default)]
    pub udp_port: Option<u16>,
    /// Delay between reconnection attempts after QTM went away, ms.
    #[serde(default = "default_reconnect_ms")]
    pub reconnect_interval_ms: u64,
    #[serde(default)]
    pub bodies: Vec<BodyMapping>,
    #[serde(default)]
    pub frame: FrameConfig,
    #[serde(default)]
    pub validation: ValidationConfig,
}

fn default_qtm_base_port() -> u16 {
    22222
}

/// One rigid body the mocap system tracks, and the name flockd knows it by.
///
/// Matching: by `id` when given (NatNet streaming id, VRPN sensor number, Qualisys 1-based
/// position in the 6DOF body list), else by `rigid_body` (the system's name), else by `name`
/// itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyMapping {
    /// flockd's name for the body: the drone's mocap name in the `drones` list.
    pub name: String,
    #[serde(default)]
    pub id: Option<i32>,
    #[serde(default)]
    pub rigid_body: Option<String>,
}

/// Which axis of the mocap frame points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpAxis {
    /// Y up (Motive's default): world = (x, −z, y).
    Y,
    /// Z up: world = (x, y, z).
    Z,
}

/// Length unit the system streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LengthUnit {
    M,
    Mm,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn to_metres(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Mm => 0.001,
        }
    }
}

/// Mocap frame → world frame. Unset fields take the system's default.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrameConfig {
    /// Shorthand for the usual two conventions; ignored when `axes` is set.
    pub up_axis: Option<UpAxis>,
    /// Explicit axes: world x, y, z as signed mocap axes, e.g. `["x", "-z", "y"]`. Must be a
    /// rotation (a mirror cannot carry a quaternion).
    pub axes: Option<[String; 3]>,
    pub units: Option<LengthUnit>,
    /// Added to every position after rotation and scaling, metres (world frame).
    pub offset_m: Option<[f64; 3]>,
}

/// Thresholds for dropping bad samples before they reach the planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ValidationConfig {
    /// Fastest plausible body speed, m/s: a sample further from the last accepted one than
    /// `max_speed_m_s · Δt + jump_margin_m` is an absurd jump.
    pub max_speed_m_s: f64,
    /// Slack added to the jump bound, m (covers noise and mislabelled frames).
    pub jump_margin_m: f64,
    /// After this long without an accepted sample a body is re-acquired wherever it is, ms.
    pub reacquire_after_ms: f64,
    /// A sample older than this when polled, or this much later than the best transport
    /// delay seen, is stale, ms.
    pub max_age_ms: f64,
    /// Largest accepted |‖q‖ − 1| before a quaternion is rejected (smaller errors are
    /// renormalised).
    pub quaternion_norm_tolerance: f64,
}

impl Default for ValidationConfig {
    fn default() -> Self {
        Self {
            max_speed_m_s: 10.0,
            jump_margin_m: 0.05,
            reacquire_after_ms: 500.0,
            max_age_ms: 100.0,
            quaternion_norm_tolerance: 0.05,
        }
    }
}

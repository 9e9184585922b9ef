//! Pre-flight checks, the pure part: the `[preflight]` thresholds, what was measured per
//! drone, and the verdict (PASS / WARN / FAIL per check, a report per swarm).
//!
//! Contract:
//! - [`evaluate`] turns one drone's [`DroneMeasurements`] into four [`CheckResult`]s, in
//!   this order: `link`, `battery`, `mocap`, `firmware_params`. It does no I/O; the
//!   measurements come from `drive::preflight` (over the real CRTP link and the mocap
//!   source) or from a test.
//! - A check FAILs when flying would be unsafe or impossible, WARNs when it would fly but
//!   something looks off, PASSes otherwise. Every non-passing check carries one line
//!   saying what was measured against which limit ([`CheckResult::problem`]).
//! - [`PreflightReport::ok`] is true when no check of any drone FAILs (warnings pass).
//!
//! The rules:
//! - **link**: the share of `probe_packets` null packets acknowledged is at least
//!   `min_ack_ratio`; more than one retransmission per packet on average is a warning.
//! - **battery** (`pm.vbat`, `pm.batteryLevel`, `pm.state` from the firmware's log
//!   subsystem): `pm.vbat` at rest at least `min_battery_v` (a Crazyflie 1-cell LiPo
//!   reads about 4.2 V full and 3.0 V empty; below about 3.8 V at rest it is too low to
//!   take off), `pm.state` not 3 (low power) or 4 (shut down); 1 and 2 (charging,
//!   charged: on USB power) are warnings.
//! - **mocap**: the drone's rigid body was seen, its newest pose is at most
//!   `max_pose_age_ms` old, it is not below the floor (z ≥ −[`FLOOR_TOLERANCE_M`]: a
//!   wrong up axis, sign or offset puts bodies there), it is within `max_position_error_m`
//!   of the drone's `initial_position`, and its body z axis is within `max_tilt_deg` of
//!   the world's z (upright; a y-up frame read as z-up shows as a 90° tilt). A pose
//!   without orientation is a warning.
//! - **firmware_params**: every param the station sets at connect
//!   ([`station_params`]: `stabilizer.estimator` = 2, `stabilizer.controller` as
//!   `flight.controller`) is in the firmware's param TOC, accepted the value and reads it
//!   back. `commander.enHighLevel` is not checked: current firmware ignores it (it is
//!   deprecated and defaults to 0).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::config::FirmwareController;

/// Below this z (m) a body is under the floor.
pub const FLOOR_TOLERANCE_M: f64 = 0.05;
/// Mean retransmissions per probe packet above which the link is a warning.
pub const WARN_RETRIES_PER_PACKET: f64 = 1.0;

/// `[preflight]`: the thresholds and how long to wait.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PreflightConfig {
    /// Lowest `pm.vbat` at rest that may take off, V.
    pub min_battery_v: f64,
    /// Null packets sent to each drone to measure its link.
    pub probe_packets: u32,
    /// Lowest share of probe packets acknowledged (0..=1).
    pub min_ack_ratio: f64,
    /// Largest distance of the mocap pose from `initial_position`, m.
    pub max_position_error_m: f64,
    /// Largest tilt of the body's z axis from the world's z, degrees.
    pub max_tilt_deg: f64,
    /// Oldest acceptable newest pose, ms.
    pub max_pose_age_ms: f64,
    /// How long to wait for every drone's rigid body, s.
    pub mocap_wait_s: f64,
    /// How long to wait for one answer from a drone, s.
    pub answer_timeout_s: f64,
}

impl Default for PreflightConfig {
    fn default() -> Self {
        Self {
            min_battery_v: 3.8,
            probe_packets: 20,
            min_ack_ratio: 0.9,
            max_position_error_m: 0.1,
            max_tilt_deg: 10.0,
            max_pose_age_ms: 200.0,
            mocap_wait_s: 5.0,
            answer_timeout_s: 0.5,
        }
    }
}

/// A param the station sets at connect, with its value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StationParam {
    pub group: &'static str,
    pub name: &'static str,
    pub value: u8,
}

/// The params the station's configure phase sets (`station::flight::setup_before_pose`).
pub fn station_params(controller: FirmwareController) -> [StationParam; 2] {
    [
        StationParam {
            group: "stabilizer",
            name: "estimator",
            value: 2,
        },
        StationParam {
            group: "stabilizer",
            name: "controller",
            value: controller.param_value(),
        },
    ]
}

/// The link probe: null packets sent and what became of them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkMeasurement {
    pub sent: u32,
    pub acked: u32,
    /// Retransmissions over the acknowledged packets.
    pub retries: u32,
    /// Mean RSSI of the acks, when the radio reports it, dBm.
    pub rssi_dbm: Option<f64>,
    /// The radio's error, when sending failed.
    pub error: Option<String>,
}

/// The battery as the firmware logs it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BatteryMeasurement {
    pub vbat_v: f64,
    pub level_percent: Option<f64>,
    pub pm_state: Option<i64>,
}

/// The newest mocap pose of the drone's body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMeasurement {
    pub position: [f64; 3],
    /// Angle between the body's z axis and the world's z, degrees; `None` without
    /// orientation.
    pub tilt_deg: Option<f64>,
    /// Age of the pose when the check ended, s.
    pub age_s: f64,
}

/// One station param read back after setting it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamMeasurement {
    /// `group.name`.
    pub param: String,
    pub expected: f64,
    /// The value read back, or why it could not be set or read.
    pub read: Result<f64, String>,
}

/// Everything measured for one drone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DroneMeasurements {
    pub name: String,
    pub uri: String,
    pub mocap_body: String,
    pub initial_position: [f64; 3],
    pub link: LinkMeasurement,
    pub battery: Result<BatteryMeasurement, String>,
    /// `None`: the body was not seen.
    pub pose: Option<PoseMeasurement>,
    /// How long the mocap was watched, s (for the message when the body was not seen).
    pub mocap_waited_s: f64,
    pub params: Result<Vec<ParamMeasurement>, String>,
}

/// PASS, WARN or FAIL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckStatus {
    Pass,
    Warn,
    Fail,
}

impl CheckStatus {
    /// `PASS`, `WARN`, `FAIL`.
    pub fn label(self) -> &'static str {
        match self {
            CheckStatus::Pass => "PASS",
            CheckStatus::Warn => "WARN",
            CheckStatus::Fail => "FAIL",
        }
    }
}

/// Which check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckName {
    Link,
    Battery,
    Mocap,
    FirmwareParams,
}

impl CheckName {
    /// The snake_case name used in tables, messages and JSON.
    pub fn name(self) -> &'static str {
        match self {
            CheckName::Link => "link",
            CheckName::Battery => "battery",
            CheckName::Mocap => "mocap",
            CheckName::FirmwareParams => "firmware_params",
        }
    }
}

/// One check of one drone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckResult {
    pub check: CheckName,
    pub status: CheckStatus,
    /// What was measured, with units (`4.15 V, level 100 %, pm.state 0 (on battery)`).
    pub measured: String,
    /// Why it is not a PASS (`None` for a PASS).
    pub problem: Option<String>,
    /// The measured numbers by name, unit in the name (`vbat_v`, `ack_ratio`, `tilt_deg`).
    pub values: BTreeMap<String, f64>,
}

/// Every check of one drone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DronePreflight {
    pub name: String,
    pub uri: String,
    /// No check FAILs.
    pub ok: bool,
    pub checks: Vec<CheckResult>,
}

/// The whole swarm's pre-flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PreflightReport {
    /// No check of any drone FAILs.
    pub ok: bool,
    pub drones: Vec<DronePreflight>,
}

impl PreflightReport {
    pub fn new(drones: Vec<DronePreflight>) -> Self {
        Self {
            ok: drones.iter().all(|d| d.ok),
            drones,
        }
    }

    /// One line per non-passing check: `cf3: battery: FAIL: 3.50 V is below …`.
    pub fn problems(&self) -> Vec<String> {
        let mut out = Vec::new();
        for d in &self.drones {
            for c in &d.checks {
                if let Some(p) = &c.problem {
                    out.push(format!(
                        "{}: {}: {}: {p}",
                        d.name,
                        c.check.name(),
                        c.status.label()
                    ));
                }
            }
        }
        out
    }

    /// `cf3 (battery), cf5 (mocap, link)`: the drones with a FAIL and their failing checks.
    pub fn failed_summary(&self) -> String {
        self.drones
            .iter()
            .filter(|d| !d.ok)
            .map(|d| {
                let failed: Vec<&str> = d
                    .checks
                    .iter()
                    .filter(|c| c.status == CheckStatus::Fail)
                    .map(|c| c.check.name())
                    .collect();
                format!("{} ({})", d.name, failed.join(", "))
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The report as text: per drone a header line and one line per check (status, check,
    /// what was measured), then the verdict.
    pub fn table(&self) -> String {
        let mut out = String::new();
        for d in &self.drones {
            out.push_str(&format!("{} ({})\n", d.name, d.uri));
            for c in &d.checks {
                out.push_str(&format!(
                    "  {}  {:<15}  {}\n",
                    c.status.label(),
                    c.check.name(),
                    c.measured
                ));
            }
        }
        let n = self.drones.len();
        let failed = self.drones.iter().filter(|d| !d.ok).count();
        if self.ok {
            out.push_str(&format!(
                "preflight: PASS ({n} drone{})\n",
                if n == 1 { "" } else { "s" }
            ));
        } else {
            out.push_str(&format!(
                "preflight: FAIL ({failed} of {n} drone{}: {})\n",
                if n == 1 { "" } else { "s" },
                self.failed_summary()
            ));
        }
        out
    }
}

/// A check result under construction: the worst status wins, problems are joined.
struct Verdict {
    status: CheckStatus,
    problems: Vec<String>,
    values: BTreeMap<String, f64>,
}

impl Verdict {
    fn new() -> Self {
        Self {
            status: CheckStatus::Pass,
            problems: Vec::new(),
            values: BTreeMap::new(),
        }
    }

    fn flag(&mut self, status: CheckStatus, problem: String) {
        self.status = self.status.max(status);
        self.problems.push(problem);
    }

    fn value(&mut self, key: &str, v: f64) {
        self.values.insert(key.to_string(), v);
    }

    fn done(self, check: CheckName, measured: String) -> CheckResult {
        CheckResult {
            check,
            status: self.status,
            measured,
            problem: (!self.problems.is_empty()).then(|| self.problems.join("; ")),
            values: self.values,
        }
    }
}

/// Every check of one drone (see the module docs for the rules).
pub fn evaluate(config: &PreflightConfig, m: &DroneMeasurements) -> DronePreflight {
    let checks = vec![
        link_check(config, &m.link),
        battery_check(config, &m.battery),
        mocap_check(config, m),
        params_check(&m.params),
    ];
    DronePreflight {
        name: m.name.clone(),
        uri: m.uri.clone(),
        ok: checks.iter().all(|c| c.status != CheckStatus::Fail),
        checks,
    }
}

fn link_check(config: &PreflightConfig, link: &LinkMeasurement) -> CheckResult {
    let mut v = Verdict::new();
    let ratio = if link.sent == 0 {
        0.0
    } else {
        f64::from(link.acked) / f64::from(link.sent)
    };
    let retries = if link.acked == 0 {
        0.0
    } else {
        f64::from(link.retries) / f64::from(link.acked)
    };
    v.value("sent", f64::from(link.sent));
    v.value("acked", f64::from(link.acked));
    v.value("ack_ratio", ratio);
    v.value("retries_per_packet", retries);
    let mut measured = format!(
        "{}/{} probe packets acked ({:.0} %), {retries:.2} retries/packet",
        link.acked,
        link.sent,
        ratio * 100.0
    );
    if let Some(rssi) = link.rssi_dbm {
        v.value("rssi_dbm", rssi);
        measured.push_str(&format!(", RSSI {rssi:.0} dBm"));
    }
    if let Some(e) = &link.error {
        v.flag(CheckStatus::Fail, format!("the radio failed: {e}"));
    } else if link.acked == 0 {
        v.flag(
            CheckStatus::Fail,
            format!("no answer to {} probe packets", link.sent),
        );
    } else if ratio < config.min_ack_ratio {
        v.flag(
            CheckStatus::Fail,
            format!(
                "{:.0} % of probe packets acked, below preflight.min_ack_ratio = {}",
                ratio * 100.0,
                config.min_ack_ratio
            ),
        );
    } else if retries > WARN_RETRIES_PER_PACKET {
        v.flag(
            CheckStatus::Warn,
            format!("a weak link: {retries:.2} retransmissions per packet"),
        );
    }
    v.done(CheckName::Link, measured)
}

fn pm_state_text(state: i64) -> &'static str {
    match state {
        0 => "on battery",
        1 => "charging",
        2 => "charged",
        3 => "low power",
        4 => "shut down",
        _ => "unknown",
    }
}

fn battery_check(
    config: &PreflightConfig,
    battery: &Result<BatteryMeasurement, String>,
) -> CheckResult {
    let mut v = Verdict::new();
    let b = match battery {
        Ok(b) => b,
        Err(e) => {
            v.flag(CheckStatus::Fail, format!("pm.vbat not read: {e}"));
            return v.done(CheckName::Battery, "not read".into());
        }
    };
    v.value("vbat_v", b.vbat_v);
    let mut measured = format!("{:.2} V (min {:.2} V)", b.vbat_v, config.min_battery_v);
    if let Some(level) = b.level_percent {
        v.value("level_percent", level);
        measured.push_str(&format!(", level {level:.0} %"));
    }
    if !b.vbat_v.is_finite() || b.vbat_v < config.min_battery_v {
        v.flag(
            CheckStatus::Fail,
            format!(
                "pm.vbat {:.2} V is below preflight.min_battery_v = {} V: charge or swap the battery",
                b.vbat_v, config.min_battery_v
            ),
        );
    }
    if let Some(state) = b.pm_state {
        v.value("pm_state", state as f64);
        measured.push_str(&format!(", pm.state {state} ({})", pm_state_text(state)));
        match state {
            3 | 4 => v.flag(
                CheckStatus::Fail,
                format!("pm.state {state} ({})", pm_state_text(state)),
            ),
            1 | 2 => v.flag(
                CheckStatus::Warn,
                format!(
                    "pm.state {state} ({}): on USB power, pm.vbat is not the battery's",
                    pm_state_text(state)
                ),
            ),
            _ => {}
        }
    }
    v.done(CheckName::Battery, measured)
}

fn mocap_check(config: &PreflightConfig, m: &DroneMeasurements) -> CheckResult {
    let mut v = Verdict::new();
    let Some(pose) = &m.pose else {
        v.flag(
            CheckStatus::Fail,
            format!(
                "rigid body {:?} not seen in {:.1} s",
                m.mocap_body, m.mocap_waited_s
            ),
        );
        return v.done(CheckName::Mocap, format!("body {} not seen", m.mocap_body));
    };
    let [x, y, z] = pose.position;
    let [ix, iy, iz] = m.initial_position;
    let error = ((x - ix).powi(2) + (y - iy).powi(2) + (z - iz).powi(2)).sqrt();
    let age_ms = pose.age_s * 1000.0;
    v.value("x_m", x);
    v.value("y_m", y);
    v.value("z_m", z);
    v.value("position_error_m", error);
    v.value("age_ms", age_ms);
    let mut measured = format!(
        "body {} at ({}, {}, {}) m, {error:.3} m from initial_position, pose {age_ms:.0} ms old",
        m.mocap_body,
        centimetres(x),
        centimetres(y),
        centimetres(z)
    );
    match pose.tilt_deg {
        Some(t) => {
            v.value("tilt_deg", t);
            measured.push_str(&format!(", tilt {t:.1}°"));
        }
        None => v.flag(
            CheckStatus::Warn,
            "no orientation: uprightness not checked".into(),
        ),
    }
    let fresh = age_ms <= config.max_pose_age_ms;
    let above_floor = z >= -FLOOR_TOLERANCE_M;
    let near = error <= config.max_position_error_m;
    if !fresh {
        v.flag(
            CheckStatus::Fail,
            format!(
                "the newest pose is {age_ms:.0} ms old (preflight.max_pose_age_ms = {})",
                config.max_pose_age_ms
            ),
        );
    }
    if !above_floor {
        v.flag(
            CheckStatus::Fail,
            format!(
                "z = {z:.2} m is below the floor: check [mocap.frame] up_axis, axes and offset_m"
            ),
        );
    }
    if !near {
        v.flag(
            CheckStatus::Fail,
            format!(
                "{error:.3} m from initial_position ({ix}, {iy}, {iz}) (preflight.max_position_error_m = {}): put the drone there or fix initial_position",
                config.max_position_error_m
            ),
        );
    }
    if let Some(t) = pose.tilt_deg {
        let upright = t <= config.max_tilt_deg;
        if !upright {
            v.flag(
                CheckStatus::Fail,
                format!(
                    "tilted {t:.1}° (preflight.max_tilt_deg = {}): not upright, or the mocap axes are wrong",
                    config.max_tilt_deg
                ),
            );
        }
    }
    v.done(CheckName::Mocap, measured)
}

/// `v` with two decimals, never `-0.00`.
fn centimetres(v: f64) -> String {
    let text = format!("{v:.2}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

fn number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

fn params_check(params: &Result<Vec<ParamMeasurement>, String>) -> CheckResult {
    let mut v = Verdict::new();
    let params = match params {
        Ok(p) => p,
        Err(e) => {
            v.flag(CheckStatus::Fail, format!("params not read: {e}"));
            return v.done(CheckName::FirmwareParams, "not read".into());
        }
    };
    let mut shown = Vec::new();
    for p in params {
        match &p.read {
            Ok(read) => {
                v.value(&p.param, *read);
                shown.push(format!("{} = {}", p.param, number(*read)));
                if read != &p.expected {
                    v.flag(
                        CheckStatus::Fail,
                        format!(
                            "{} reads {} after flockd set it to {}",
                            p.param,
                            number(*read),
                            number(p.expected)
                        ),
                    );
                }
            }
            Err(e) => {
                shown.push(format!("{} ?", p.param));
                v.flag(CheckStatus::Fail, format!("{}: {e}", p.param));
            }
        }
    }
    v.done(CheckName::FirmwareParams, shown.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> DroneMeasurements {
        DroneMeasurements {
            name: "cf1".into(),
            uri: "sim://0/E7E7E7E701".into(),
            mocap_body: "cf1".into(),
            initial_position: [1.0, 2.0, 0.0],
            link: LinkMeasurement {
                sent: 20,
                acked: 20,
                retries: 0,
                rssi_dbm: None,
                error: None,
            },
            battery: Ok(BatteryMeasurement {
                vbat_v: 4.1,
                level_percent: Some(95.0),
                pm_state: Some(0),
            }),
            pose: Some(PoseMeasurement {
                position: [1.01, 2.0, 0.0],
                tilt_deg: Some(1.0),
                age_s: 0.01,
            }),
            mocap_waited_s: 0.5,
            params: Ok(station_params(FirmwareController::Lee)
                .iter()
                .map(|p| ParamMeasurement {
                    param: format!("{}.{}", p.group, p.name),
                    expected: f64::from(p.value),
                    read: Ok(f64::from(p.value)),
                })
                .collect()),
        }
    }

    fn status_of(d: &DronePreflight, check: CheckName) -> CheckStatus {
        d.checks.iter().find(|c| c.check == check).unwrap().status
    }

    #[test]
    fn good_measurements_pass_every_check() {
        let d = evaluate(&PreflightConfig::default(), &good());
        assert!(d.ok);
        assert!(d.checks.iter().all(|c| c.status == CheckStatus::Pass));
        let names: Vec<_> = d.checks.iter().map(|c| c.check.name()).collect();
        assert_eq!(names, ["link", "battery", "mocap", "firmware_params"]);
    }

    #[test]
    fn each_limit_fails_its_own_check_and_names_the_key() {
        let c = PreflightConfig::default();
        let mut m = good();
        m.battery = Ok(BatteryMeasurement {
            vbat_v: 3.5,
            level_percent: Some(35.0),
            pm_state: Some(0),
        });
        let d = evaluate(&c, &m);
        assert!(!d.ok);
        assert_eq!(status_of(&d, CheckName::Battery), CheckStatus::Fail);
        assert_eq!(status_of(&d, CheckName::Link), CheckStatus::Pass);
        let report = PreflightReport::new(vec![d]);
        assert!(!report.ok);
        assert!(report.problems()[0].starts_with("cf1: battery: FAIL: pm.vbat 3.50 V"));
        assert!(report.problems()[0].contains("preflight.min_battery_v"));
        assert_eq!(report.failed_summary(), "cf1 (battery)");

        let mut m = good();
        m.link.acked = 15;
        assert_eq!(
            status_of(&evaluate(&c, &m), CheckName::Link),
            CheckStatus::Fail
        );
        m.link.acked = 20;
        m.link.retries = 30;
        assert_eq!(
            status_of(&evaluate(&c, &m), CheckName::Link),
            CheckStatus::Warn
        );

        for pose in [
            PoseMeasurement {
                position: [1.5, 2.0, 0.0],
                tilt_deg: Some(0.0),
                age_s: 0.0,
            },
            PoseMeasurement {
                position: [1.0, 2.0, -0.3],
                tilt_deg: Some(0.0),
                age_s: 0.0,
            },
            PoseMeasurement {
                position: [1.0, 2.0, 0.0],
                tilt_deg: Some(90.0),
                age_s: 0.0,
            },
            PoseMeasurement {
                position: [1.0, 2.0, 0.0],
                tilt_deg: Some(0.0),
                age_s: 1.0,
            },
        ] {
            let mut m = good();
            m.pose = Some(pose);
            let d = evaluate(&c, &m);
            assert_eq!(status_of(&d, CheckName::Mocap), CheckStatus::Fail, "{d:?}");
        }
        let mut m = good();
        m.pose = None;
        let d = evaluate(&c, &m);
        assert!(!d.ok);
        let mocap = d
            .checks
            .iter()
            .find(|x| x.check == CheckName::Mocap)
            .unwrap();
        assert_eq!(mocap.status, CheckStatus::Fail);
        assert!(mocap.problem.as_ref().unwrap().contains("\"cf1\" not seen"));
    }

    #[test]
    fn a_param_read_back_wrong_or_missing_fails_and_usb_power_warns() {
        let c = PreflightConfig::default();
        let mut m = good();
        if let Ok(p) = &mut m.params {
            p[1].read = Ok(0.0);
        }
        let d = evaluate(&c, &m);
        let check = &d.checks[3];
        assert_eq!(check.status, CheckStatus::Fail);
        assert_eq!(
            check.problem.as_deref(),
            Some("stabilizer.controller reads 0 after flockd set it to 5")
        );
        m.params = Err("no answer".into());
        assert_eq!(
            status_of(&evaluate(&c, &m), CheckName::FirmwareParams),
            CheckStatus::Fail
        );

        let mut m = good();
        m.battery = Ok(BatteryMeasurement {
            vbat_v: 4.2,
            level_percent: None,
            pm_state: Some(1),
        });
        let d = evaluate(&c, &m);
        assert_eq!(status_of(&d, CheckName::Battery), CheckStatus::Warn);
        assert!(d.ok, "a warning passes");
    }
}

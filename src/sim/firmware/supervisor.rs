//! The supervisor: arming, flying/landed, the commander watchdog, emergency stop.
//!
//! Firmware rules (crazyflie-firmware `supervisor.c`, `commander.c`), evaluated at 25 Hz (every 40 ms of
//! firmware time, so thresholds fire up to 40 ms late) except where noted:
//! - Brushed Crazyflie 2.x auto-arms: after boot (and after a reset) it is armed and
//!   ready to fly. An explicit disarm (port 9 `[01, 0]`) makes it unable to fly.
//! - "Flying" = some motor above idle (idle thrust is 0 on a brushed Crazyflie) within the
//!   last 2000 ms. ReadyToFly → Flying when that becomes true; Flying → Landed when it
//!   becomes false; Landed → Reset after 3000 ms, then armed again (auto-arm).
//! - Disarmed while Flying or Landed → Reset at the next evaluation (the firmware's
//!   supervisor state machine checks "not armed" before "not flying"), which here ends in
//!   PreFlightChecksPassed, unarmed: a drone disarmed right after its landing does not
//!   report Flying for the 2 s of the is-flying hysteresis.
//! - Commander watchdog, only from Flying / WarningLevelOut: setpoint age > 500 ms →
//!   WarningLevelOut (x/y disabled, roll = pitch = 0, yaw rate 0, z kept); a fresh setpoint
//!   returns to Flying; age > 2000 ms → ExceptFreeFall → Locked (motors off).
//! - Emergency stop (port 9 cmd 3, port 6 type 3, param `stabilizer.stop`) locks at once
//!   (handled when received). The e-stop watchdog starts with the first keep-alive; 1000 ms
//!   without one locks.
//! - Locked has no exit but a reboot. When the supervisor says the drone cannot fly,
//!   setpoints are replaced by the null setpoint and HL commands return EBUSY.
//!
//! Not modelled: tumble/crash detection (needs the accelerometer thresholds of a real
//! airframe), the 30 s preflight timeout, brushless arming spin-up.

use crate::sim::setpoint::{AxisMode, Setpoint};

/// Supervisor state (firmware `supervisorState_t`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SupervisorState {
    PreFlightChecksPassed,
    ReadyToFly,
    Flying,
    Landed,
    WarningLevelOut,
    ExceptFreeFall,
    Locked,
}

impl SupervisorState {
    /// The state's name in reports: snake_case, after the firmware's `supervisorState_t`.
    pub fn name(self) -> &'static str {
        match self {
            SupervisorState::PreFlightChecksPassed => "pre_flight_checks_passed",
            SupervisorState::ReadyToFly => "ready_to_fly",
            SupervisorState::Flying => "flying",
            SupervisorState::Landed => "landed",
            SupervisorState::WarningLevelOut => "warning_level_out",
            SupervisorState::ExceptFreeFall => "except_free_fall",
            SupervisorState::Locked => "locked",
        }
    }
}

/// Watchdog thresholds, ms.
pub const WATCHDOG_WARNING_MS: u64 = 500;
pub const WATCHDOG_TIMEOUT_MS: u64 = 2000;
pub const IS_FLYING_HOLD_MS: u64 = 2000;
pub const LANDED_TIMEOUT_MS: u64 = 3000;
pub const EMERGENCY_STOP_WATCHDOG_MS: u64 = 1000;
/// The supervisor runs every 40 ms (25 Hz).
pub const SUPERVISOR_PERIOD_MS: u64 = 40;

/// Why the drone locked (for tests and the station's diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LockReason {
    CommanderWatchdog,
    EmergencyStop,
    EmergencyStopWatchdog,
}

#[derive(Debug, Clone)]
pub struct Supervisor {
    state: SupervisorState,
    armed: bool,
    auto_armed: bool,
    last_motors_active_ms: Option<u64>,
    landed_since_ms: u64,
    keep_alive_ms: Option<u64>,
    lock_reason: Option<LockReason>,
}

impl Default for Supervisor {
    fn default() -> Self {
        Self::new()
    }
}

impl Supervisor {
    /// Fresh after boot: auto-armed, ready to fly.
    pub fn new() -> Self {
        Self {
            state: SupervisorState::ReadyToFly,
            armed: true,
            auto_armed: true,
            last_motors_active_ms: None,
            landed_since_ms: 0,
            keep_alive_ms: None,
            lock_reason: None,
        }
    }

    pub fn state(&self) -> SupervisorState {
        self.state
    }

    pub fn lock_reason(&self) -> Option<LockReason> {
        self.lock_reason
    }

    pub fn is_locked(&self) -> bool {
        self.state == SupervisorState::Locked || self.state == SupervisorState::ExceptFreeFall
    }

    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// Whether setpoints may reach the motors.
    pub fn can_fly(&self) -> bool {
        self.armed
            && matches!(
                self.state,
                SupervisorState::ReadyToFly
                    | SupervisorState::Flying
                    | SupervisorState::WarningLevelOut
            )
    }

    /// "is flying" as the firmware defines it.
    pub fn is_flying(&self, now_ms: u64) -> bool {
        self.last_motors_active_ms
            .is_some_and(|t| now_ms.saturating_sub(t) < IS_FLYING_HOLD_MS)
    }

    /// Called every 1 kHz tick with whether any motor is above idle.
    pub fn note_motors(&mut self, now_ms: u64, any_motor_active: bool) {
        if any_motor_active {
            self.last_motors_active_ms = Some(now_ms);
        }
    }

    fn lock(&mut self, reason: LockReason) {
        if self.state != SupervisorState::Locked {
            self.lock_reason = Some(reason);
        }
        self.state = SupervisorState::Locked;
    }

    /// Emergency stop: locks at once, until reboot.
    pub fn emergency_stop(&mut self) {
        self.lock(LockReason::EmergencyStop);
    }

    /// Emergency-stop watchdog keep-alive.
    pub fn keep_alive(&mut self, now_ms: u64) {
        self.keep_alive_ms = Some(now_ms);
    }

    /// Arm / disarm request; returns (success, is_armed).
    pub fn request_arming(&mut self, arm: bool) -> (bool, bool) {
        if self.is_locked() {
            return (false, self.armed);
        }
        self.armed = arm;
        if !arm {
            self.auto_armed = false;
            if self.state == SupervisorState::ReadyToFly || self.state == SupervisorState::Landed {
                self.state = SupervisorState::PreFlightChecksPassed;
            }
        } else if self.state == SupervisorState::PreFlightChecksPassed {
            self.state = SupervisorState::ReadyToFly;
        }
        (true, self.armed)
    }

    /// The 25 Hz evaluation. `setpoint_age_ms` is the commander's setpoint age.
    pub fn update(&mut self, now_ms: u64, setpoint_age_ms: u64) {
        if let Some(t) = self.keep_alive_ms {
            if now_ms.saturating_sub(t) > EMERGENCY_STOP_WATCHDOG_MS {
                self.lock(LockReason::EmergencyStopWatchdog);
            }
        }
        let flying = self.is_flying(now_ms);
        self.state = match self.state {
            SupervisorState::Locked => SupervisorState::Locked,
            SupervisorState::ExceptFreeFall => {
                self.lock(LockReason::CommanderWatchdog);
                SupervisorState::Locked
            }
            SupervisorState::PreFlightChecksPassed => {
                if self.armed {
                    SupervisorState::ReadyToFly
                } else {
                    SupervisorState::PreFlightChecksPassed
                }
            }
            SupervisorState::ReadyToFly => {
                if flying {
                    SupervisorState::Flying
                } else {
                    SupervisorState::ReadyToFly
                }
            }
            SupervisorState::Flying | SupervisorState::WarningLevelOut => {
                if setpoint_age_ms > WATCHDOG_TIMEOUT_MS {
                    self.lock_reason = Some(LockReason::CommanderWatchdog);
                    SupervisorState::ExceptFreeFall
                } else if !self.armed && self.state == SupervisorState::Flying {
                    SupervisorState::PreFlightChecksPassed
                } else if !flying {
                    self.landed_since_ms = now_ms;
                    SupervisorState::Landed
                } else if setpoint_age_ms > WATCHDOG_WARNING_MS {
                    SupervisorState::WarningLevelOut
                } else {
                    SupervisorState::Flying
                }
            }
            SupervisorState::Landed => {
                if !self.armed {
                    SupervisorState::PreFlightChecksPassed
                } else if flying {
                    SupervisorState::Flying
                } else if now_ms.saturating_sub(self.landed_since_ms) > LANDED_TIMEOUT_MS {
                    // Reset, then auto-arm again (armed here, see above).
                    SupervisorState::ReadyToFly
                } else {
                    SupervisorState::Landed
                }
            }
        };
    }

    /// What the stabilizer flies given the commander's setpoint.
    pub fn filter_setpoint(&self, setpoint: &Setpoint) -> Setpoint {
        match self.state {
            SupervisorState::WarningLevelOut => {
                let mut sp = *setpoint;
                sp.mode.x = AxisMode::Disable;
                sp.mode.y = AxisMode::Disable;
                sp.mode.roll = AxisMode::Abs;
                sp.mode.pitch = AxisMode::Abs;
                sp.mode.yaw = AxisMode::Velocity;
                sp.attitude.x = 0.0;
                sp.attitude.y = 0.0;
                sp.attitude_rate.z = 0.0;
                sp
            }
            _ if !self.can_fly() => Setpoint::default(),
            _ => *setpoint,
        }
    }

    /// The `supervisor.info` bitfield (port 9 channel 0 `[0x0C]`): bit 0 canBeArmed,
    /// 1 isArmed, 2 autoArmed, 3 canFly, 4 isFlying, 5 tumbled, 6 locked, 7 crashed,
    /// 8 HL active, 9 HL trajectory finished, 10 HL disabled.
    pub fn info_bits(&self, now_ms: u64, hl_active: bool, hl_finished: bool) -> u16 {
        let mut bits = 0u16;
        let mut set = |bit: u16, on: bool| {
            if on {
                bits |= 1 << bit;
            }
        };
        set(0, !self.is_locked());
        set(1, self.armed);
        set(2, self.auto_armed);
        set(3, self.can_fly());
        set(4, self.is_flying(now_ms));
        set(6, self.is_locked());
        set(8, hl_active);
        set(9, hl_finished);
        bits
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Motors on from 0 to `until_ms`, evaluated every 40 ms as the firmware does.
    fn flown_until(until_ms: u64) -> Supervisor {
        let mut s = Supervisor::new();
        for t in 0..=until_ms {
            s.note_motors(t, true);
            if t.is_multiple_of(SUPERVISOR_PERIOD_MS) {
                s.update(t, 0);
            }
        }
        assert_eq!(s.state(), SupervisorState::Flying);
        s
    }

    #[test]
    fn a_drone_disarmed_after_landing_leaves_flying_at_the_next_evaluation() {
        let mut s = flown_until(4000);
        // Landed: motors off, then the station's disarm.
        assert_eq!(s.request_arming(false), (true, false));
        s.update(4040, 0);
        assert_eq!(s.state(), SupervisorState::PreFlightChecksPassed);
        assert!(!s.can_fly());
        s.update(9000, 0);
        assert_eq!(s.state(), SupervisorState::PreFlightChecksPassed);
    }

    #[test]
    fn an_armed_drone_is_flying_for_the_hysteresis_then_landed_then_ready() {
        let mut s = flown_until(4000);
        // Motors off after 4000 ms: is-flying holds 2000 ms.
        s.update(5960, 0);
        assert_eq!(s.state(), SupervisorState::Flying);
        s.update(6040, 0);
        assert_eq!(s.state(), SupervisorState::Landed);
        s.update(9000, 0);
        assert_eq!(s.state(), SupervisorState::Landed);
        s.update(9080, 0);
        assert_eq!(s.state(), SupervisorState::ReadyToFly);
        assert!(s.can_fly());
    }

    #[test]
    fn a_drone_disarmed_in_landed_resets_at_once() {
        let mut s = flown_until(4000);
        s.update(6040, 0);
        assert_eq!(s.state(), SupervisorState::Landed);
        s.request_arming(false);
        s.update(6080, 0);
        assert_eq!(s.state(), SupervisorState::PreFlightChecksPassed);
    }
}

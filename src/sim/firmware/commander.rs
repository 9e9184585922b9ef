//! The commander: which setpoint the stabilizer flies, by priority, and its timestamp.
//!
//! Firmware rules (crazyflie-firmware `commander.c`, `crtp_commander_generic.c`):
//! - Priorities: disabled 0 < high-level 1 < CRTP 2 < external RX 3. A setpoint is accepted
//!   when its priority is ≥ the current one; accepting stamps the receive time.
//! - The last setpoint stays in force until replaced (the supervisor's watchdog, not the
//!   commander, decides what happens when it gets old).
//! - "Notify setpoints stop" (port 7 channel 1) relaxes the priority to the lowest level so
//!   the high-level commander's setpoints are accepted again.

use crate::sim::setpoint::Setpoint;

/// Setpoint source priority (firmware `COMMANDER_PRIORITY_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum CommanderPriority {
    Disabled = 0,
    HighLevel = 1,
    Crtp = 2,
    ExternalRx = 3,
}

/// The commander's current setpoint.
#[derive(Debug, Clone)]
pub struct Commander {
    setpoint: Setpoint,
    priority: CommanderPriority,
    /// Firmware time (ms) when the current setpoint was accepted.
    timestamp_ms: u64,
}

impl Default for Commander {
    fn default() -> Self {
        Self::new()
    }
}

impl Commander {
    pub fn new() -> Self {
        Self {
            setpoint: Setpoint::default(),
            priority: CommanderPriority::Disabled,
            timestamp_ms: 0,
        }
    }

    /// Offer a setpoint; returns whether it was accepted (priority ≥ current).
    pub fn set_setpoint(
        &mut self,
        now_ms: u64,
        setpoint: Setpoint,
        priority: CommanderPriority,
    ) -> bool {
        if priority < self.priority {
            return false;
        }
        self.setpoint = setpoint;
        self.priority = priority;
        self.timestamp_ms = now_ms;
        true
    }

    /// "Notify setpoints stop": hand control back to the lowest priority.
    pub fn relax_priority(&mut self) {
        self.priority = CommanderPriority::Disabled;
    }

    pub fn priority(&self) -> CommanderPriority {
        self.priority
    }

    /// The setpoint in force.
    pub fn setpoint(&self) -> &Setpoint {
        &self.setpoint
    }

    /// Age of the setpoint in force, ms.
    pub fn age_ms(&self, now_ms: u64) -> u64 {
        now_ms.saturating_sub(self.timestamp_ms)
    }

    /// Whether the high-level commander may feed setpoints now (nothing of higher priority
    /// is in force).
    pub fn high_level_allowed(&self) -> bool {
        self.priority <= CommanderPriority::HighLevel
    }
}

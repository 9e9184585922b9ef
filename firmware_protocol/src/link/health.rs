//! Link statistics and link-loss detection for one unicast link, in virtual time.
//!
//! Rule (as in crazyflie-link-rs): a link is lost when no ack has arrived for
//! `timeout` (default 1000 ms, the same as the Crazyflie's own `radio.isConnected`
//! window). The clock starts when the link is opened, so a drone that never answers is
//! declared lost `timeout` after opening. Link quality is cflib's statistic: the mean over
//! the last 100 exchanges of `(10 − retries) · 10` %, a failed exchange counting 0 %.
//!
//! Pure: every method takes `now` (time since the start of the run).
//!
//! ```
//! use core::time::Duration;
//! use firmware_protocol::link::{LinkHealth, DEFAULT_LINK_TIMEOUT};
//!
//! let ms = Duration::from_millis;
//! let mut health = LinkHealth::new(ms(0), DEFAULT_LINK_TIMEOUT);
//! health.on_ack(ms(10), 0, false, None); // first try: 100 %
//! health.on_no_ack(3); // lost: 0 %
//! assert_eq!(health.quality_percent(), Some(50.0));
//! assert!(!health.is_lost(ms(1010)));
//! assert!(health.is_lost(ms(1011)));
//! ```

use core::time::Duration;

/// Default link-loss timeout.
pub const DEFAULT_LINK_TIMEOUT: Duration = Duration::from_millis(1000);
/// Exchanges in the link-quality window.
pub const QUALITY_WINDOW: usize = 100;

/// Per-link counters (all since opening).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Exchanges, acked or not.
    pub sent: u64,
    /// Packets the drone acked.
    pub acked: u64,
    /// Retransmissions the dongle reported, summed.
    pub retries: u64,
    /// Acked exchanges whose status had the power-detector bit set.
    pub power_detector: u64,
    /// Downlink packets delivered (safelink repeats not counted).
    pub downlink: u64,
    /// Downlink packets dropped as safelink duplicates.
    pub duplicates: u64,
    /// Unacked exchanges since the last ack.
    pub consecutive_failures: u32,
}

/// Health of one link.
#[derive(Debug, Clone)]
pub struct LinkHealth {
    timeout: Duration,
    last_ack: Duration,
    counters: LinkCounters,
    /// Quality score (0..=100) of the last exchanges, ring buffer.
    window: [u8; QUALITY_WINDOW],
    window_len: usize,
    window_next: usize,
    last_rssi_dbm: Option<i16>,
}

impl LinkHealth {
    /// A link opened at `now` with the given loss timeout.
    pub fn new(now: Duration, timeout: Duration) -> Self {
        LinkHealth {
            timeout,
            last_ack: now,
            counters: LinkCounters::default(),
            window: [0; QUALITY_WINDOW],
            window_len: 0,
            window_next: 0,
            last_rssi_dbm: None,
        }
    }

    fn push_score(&mut self, score: u8) {
        self.window[self.window_next] = score;
        self.window_next = (self.window_next + 1) % QUALITY_WINDOW;
        self.window_len = (self.window_len + 1).min(QUALITY_WINDOW);
    }

    /// An acknowledged exchange.
    pub fn on_ack(
        &mut self,
        now: Duration,
        retries: u8,
        power_detector: bool,
        rssi_dbm: Option<i16>,
    ) {
        self.counters.sent += 1;
        self.counters.acked += 1;
        self.counters.retries += retries as u64;
        self.counters.power_detector += power_detector as u64;
        self.counters.consecutive_failures = 0;
        self.last_ack = self.last_ack.max(now);
        if rssi_dbm.is_some() {
            self.last_rssi_dbm = rssi_dbm;
        }
        self.push_score((10u8.saturating_sub(retries)).saturating_mul(10));
    }

    /// An exchange that got no ack after `arc` retries.
    pub fn on_no_ack(&mut self, arc: u8) {
        self.counters.sent += 1;
        self.counters.retries += arc as u64;
        self.counters.consecutive_failures = self.counters.consecutive_failures.saturating_add(1);
        self.push_score(0);
    }

    /// New downlink data delivered (`duplicate` for dropped safelink repeats).
    pub fn on_downlink(&mut self, duplicate: bool) {
        if duplicate {
            self.counters.duplicates += 1;
        } else {
            self.counters.downlink += 1;
        }
    }

    /// True once no ack arrived for longer than the timeout.
    pub fn is_lost(&self, now: Duration) -> bool {
        now.saturating_sub(self.last_ack) > self.timeout
    }

    /// When the link will be declared lost if no ack arrives.
    pub fn deadline(&self) -> Duration {
        self.last_ack + self.timeout
    }

    /// Time of the last ack (the link's opening time before the first).
    pub fn last_ack(&self) -> Duration {
        self.last_ack
    }

    /// A copy of the counters.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// cflib's link quality in percent over the last exchanges (`None` before the first).
    pub fn quality_percent(&self) -> Option<f32> {
        if self.window_len == 0 {
            return None;
        }
        let sum: u32 = self.window[..self.window_len]
            .iter()
            .map(|&s| s as u32)
            .sum();
        Some(sum as f32 / self.window_len as f32)
    }

    /// Fraction of sends acknowledged (`None` before the first).
    pub fn ack_rate(&self) -> Option<f32> {
        if self.counters.sent == 0 {
            None
        } else {
            Some(self.counters.acked as f32 / self.counters.sent as f32)
        }
    }

    /// RSSI of the last ack that carried one (CR 2.0 inline mode 2).
    pub fn last_rssi_dbm(&self) -> Option<i16> {
        self.last_rssi_dbm
    }
}

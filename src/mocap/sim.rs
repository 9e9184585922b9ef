//! Simulated mocap source adapter: a [`MocapSource`] over [`crate::sim::motion_capture::SimMocap`]
//! reading the true states of a shared simulated world.
//!
//! `poll(now)` first captures an exposure if one is due at the world's current time, then
//! returns the frames delivered by `now` (exposure + latency). In lock-step, call it after
//! each `world.step`; in real time, at least at the frame rate (missed exposures are
//! collapsed into one, see `SimMocap`).

use std::time::Duration;

use super::config::SimMocapConfig;
use super::{MocapError, MocapFrame, MocapSource};
use crate::sim::motion_capture::{SimMocap, SimMocapError};
use crate::sim::world::SharedWorld;

pub struct SimMocapSource {
    name: String,
    world: SharedWorld,
    mocap: SimMocap,
}

impl SimMocapSource {
    pub fn new(
        world: SharedWorld,
        config: SimMocapConfig,
        seed: u64,
    ) -> Result<Self, SimMocapError> {
        Ok(Self {
            name: "sim".to_string(),
            world,
            mocap: SimMocap::new(config, seed)?,
        })
    }

    pub fn mocap(&self) -> &SimMocap {
        &self.mocap
    }

    pub fn mocap_mut(&mut self) -> &mut SimMocap {
        &mut self.mocap
    }
}

impl MocapSource for SimMocapSource {
    fn name(&self) -> &str {
        &self.name
    }

    fn poll(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError> {
        {
            let world = self.world.lock().unwrap_or_else(|p| p.into_inner());
            self.mocap.capture(&world);
        }
        Ok(self.mocap.poll(now))
    }
}

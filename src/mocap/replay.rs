//! Replay mocap source: frames read back from a recording, delivered at their recorded time.
//!
//! `poll(now)` returns every recorded frame whose recording time (`now` of its
//! `/mocap/frames` message) is ≤ `now`, oldest first, unchanged (including `received_at`).
//! Used to dry-run the station against a recorded session; `flockd replay` itself feeds the
//! core's complete recorded inputs instead.

use std::collections::VecDeque;
use std::time::Duration;

use super::{MocapError, MocapFrame, MocapSource};
use crate::record::{RecordError, RecordingReader};

/// See the module docs.
#[derive(Debug, Clone)]
pub struct ReplayMocapSource {
    name: String,
    frames: VecDeque<(Duration, MocapFrame)>,
}

impl ReplayMocapSource {
    /// The `/mocap/frames` of a recording.
    pub fn from_recording(reader: &RecordingReader) -> Result<Self, RecordError> {
        let mut frames = reader.mocap_frames()?;
        frames.sort_by_key(|(t, _)| *t);
        Ok(Self {
            name: format!("replay:{}", reader.path().display()),
            frames: frames.into(),
        })
    }

    /// Frames with the times they are due at.
    pub fn from_frames(name: &str, mut frames: Vec<(Duration, MocapFrame)>) -> Self {
        frames.sort_by_key(|(t, _)| *t);
        Self {
            name: name.to_string(),
            frames: frames.into(),
        }
    }

    /// Frames not yet delivered.
    pub fn remaining(&self) -> usize {
        self.frames.len()
    }
}

impl MocapSource for ReplayMocapSource {
    fn name(&self) -> &str {
        &self.name
    }
    fn poll(&mut self, now: Duration) -> Result<Vec<MocapFrame>, MocapError> {
        let mut out = Vec::new();
        while self.frames.front().is_some_and(|(t, _)| *t <= now) {
            if let Some((_, f)) = self.frames.pop_front() {
                out.push(f);
            }
        }
        Ok(out)
    }
}

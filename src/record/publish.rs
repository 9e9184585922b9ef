//! One encoder, two outlets: every message of a run is encoded once and written to the
//! recording and handed to the live view ([`crate::live`]), whichever of the two the run has.
//!
//! Contract ([`Publisher::write_typed`]): a message is encoded (as its type's
//! [`RecordMessage`] says: JSON or protobuf) at most once; the recording gets every message; the live view
//! advertises each topic the first time it is published (with the same schema name, schema
//! and encoding as the recording's channel) and gets a message only while some client is
//! subscribed to its topic. Live channels carry the schema as the Foxglove WebSocket
//! protocol wants it: a JSON schema as text, a protobuf `FileDescriptorSet` in base64. Without a recording, a message nobody watches is not encoded.
//! Times: `log_time` = run start (Unix ns) + `now`, the same for both outlets.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use super::messages::base64_encode;
use super::schema::{RecordMessage, PROTOBUF};
use super::{RecordError, Recorder};
use crate::live::LiveFeed;

struct LiveOutlet {
    feed: LiveFeed,
    /// Topic → live channel id.
    channels: HashMap<String, u32>,
}

/// See the module docs.
pub struct Publisher {
    recorder: Option<Recorder>,
    live: Option<LiveOutlet>,
    start_unix_ns: u64,
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher")
            .field("recorder", &self.recorder)
            .field("live", &self.live.is_some())
            .finish()
    }
}

impl Publisher {
    /// Publish to `recorder` and/or `live`. The run starts when the recording did, else now.
    pub fn new(recorder: Option<Recorder>, live: Option<LiveFeed>) -> Self {
        let start_unix_ns = recorder.as_ref().map_or_else(
            || {
                SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(0)
            },
            Recorder::start_unix_ns,
        );
        Self {
            recorder,
            live: live.map(|feed| LiveOutlet {
                feed,
                channels: HashMap::new(),
            }),
            start_unix_ns,
        }
    }

    /// The recording written, if any.
    pub fn recorder(&self) -> Option<&Recorder> {
        self.recorder.as_ref()
    }

    /// `log_time` of a message published at `now`.
    pub fn unix_ns_at(&self, now: Duration) -> u64 {
        super::writer::log_time(self.start_unix_ns, now)
    }

    /// Publish `value` on `topic` at `now`. See the module docs.
    pub fn write_typed<T: RecordMessage>(
        &mut self,
        topic: &str,
        now: Duration,
        value: &T,
    ) -> Result<(), RecordError> {
        let live_channel = self.live.as_mut().and_then(|live| {
            let id = match live.channels.get(topic) {
                Some(&id) => id,
                None => {
                    let data = T::schema_data();
                    let schema = if T::SCHEMA_ENCODING == PROTOBUF {
                        base64_encode(&data)
                    } else {
                        String::from_utf8_lossy(&data).into_owned()
                    };
                    let id = live.feed.add_channel(
                        topic,
                        T::MESSAGE_ENCODING,
                        T::SCHEMA_NAME,
                        schema,
                        T::SCHEMA_ENCODING,
                    );
                    live.channels.insert(topic.to_string(), id);
                    id
                }
            };
            live.feed.has_subscribers(id).then_some(id)
        });
        if self.recorder.is_none() && live_channel.is_none() {
            return Ok(());
        }
        let data = value.encode().map_err(|detail| RecordError::Encode {
            topic: topic.into(),
            detail,
        })?;
        let log_time = self.unix_ns_at(now);
        if let (Some(id), Some(live)) = (live_channel, &self.live) {
            live.feed.publish(id, log_time, &data);
        }
        match self.recorder.as_mut() {
            Some(r) => r.write_encoded::<T>(topic, now, &data),
            None => Ok(()),
        }
    }

    /// Push what was recorded so far to the file.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        match self.recorder.as_mut() {
            Some(r) => r.flush(),
            None => Ok(()),
        }
    }

    /// Close the recording; its path (`None` without one).
    pub fn finish(self) -> Result<Option<PathBuf>, RecordError> {
        self.recorder.map(Recorder::finish).transpose()
    }
}

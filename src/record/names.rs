//! Drones and radios named as in the config in recorded station events (`/station/events`).
//!
//! Contract: the core's events refer to drones and radios by index (`DroneIndex`, the
//! position in `[[drones]]` / `[[radios]]`). [`RunNames::name_event`] adds, beside every
//! integer `drone`, a `drone_name` (`cf1`, …); beside every `neighbors` list of indices, a
//! `neighbor_names` list; beside every integer `radio`, a `radio_name`. Nothing is removed or
//! renamed, so readers of the indices keep working. An index without a configured name gets
//! no name. [`strip_names`] removes exactly what was added (replay compares the core's own
//! events with recorded ones, of this format or of earlier ones without names).

use serde::Serialize;
use serde_json::Value;

use super::schema::RecordSchema;
use crate::config::FlockdConfig;
use crate::station::StationEvent;

/// Fields added by [`RunNames::name_event`].
pub const ADDED_FIELDS: [&str; 3] = ["drone_name", "neighbor_names", "radio_name"];

/// The configured names of a run's drones and radios, by index.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunNames {
    pub drones: Vec<String>,
    pub radios: Vec<String>,
}

/// A station event as recorded: its JSON with the names added (same schema as
/// [`StationEvent`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct NamedStationEvent(pub Value);

impl RecordSchema for NamedStationEvent {
    const SCHEMA_NAME: &'static str = <StationEvent as RecordSchema>::SCHEMA_NAME;
    fn json_schema() -> Value {
        StationEvent::json_schema()
    }
}

fn index(v: &Value) -> Option<usize> {
    v.as_u64().and_then(|i| usize::try_from(i).ok())
}

impl RunNames {
    pub fn of(config: &FlockdConfig) -> Self {
        Self {
            drones: config.drones.iter().map(|d| d.name.clone()).collect(),
            radios: config.radios.iter().map(|r| r.name.clone()).collect(),
        }
    }

    /// `event` as recorded: see the module docs.
    pub fn name_event(&self, event: &StationEvent) -> Result<NamedStationEvent, serde_json::Error> {
        let mut v = serde_json::to_value(event)?;
        self.name_value(&mut v);
        Ok(NamedStationEvent(v))
    }

    fn name_value(&self, v: &mut Value) {
        match v {
            Value::Object(map) => {
                for value in map.values_mut() {
                    self.name_value(value);
                }
                let drone = map
                    .get("drone")
                    .and_then(index)
                    .and_then(|i| self.drones.get(i));
                if let Some(name) = drone {
                    map.insert("drone_name".into(), Value::String(name.clone()));
                }
                let radio = map
                    .get("radio")
                    .and_then(index)
                    .and_then(|i| self.radios.get(i));
                if let Some(name) = radio {
                    map.insert("radio_name".into(), Value::String(name.clone()));
                }
                let neighbors = map.get("neighbors").and_then(Value::as_array).map(|list| {
                    list.iter()
                        .map(|n| {
                            index(n)
                                .and_then(|i| self.drones.get(i))
                                .map_or(Value::Null, |s| Value::String(s.clone()))
                        })
                        .collect::<Vec<_>>()
                });
                if let Some(names) = neighbors {
                    map.insert("neighbor_names".into(), Value::Array(names));
                }
            }
            Value::Array(items) => {
                for item in items {
                    self.name_value(item);
                }
            }
            _ => {}
        }
    }
}

/// Remove the fields [`RunNames::name_event`] added, everywhere in `v`.
pub fn strip_names(v: &mut Value) {
    match v {
        Value::Object(map) => {
            for field in ADDED_FIELDS {
                map.remove(field);
            }
            for value in map.values_mut() {
                strip_names(value);
            }
        }
        Value::Array(items) => {
            for item in items {
                strip_names(item);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::DroneIndex;
    use crate::station::flight::DronePhase;

    fn names() -> RunNames {
        RunNames {
            drones: vec!["cf1".into(), "cf2".into()],
            radios: vec!["radio0".into()],
        }
    }

    #[test]
    fn drones_get_their_config_names_and_stripping_restores_the_event() {
        let e = StationEvent::DronePhase {
            t: 1.0,
            drone: DroneIndex(1),
            from: DronePhase::Flocking,
            to: DronePhase::Landing,
            reason: "land".into(),
        };
        let named = names().name_event(&e).unwrap();
        assert_eq!(named.0["drone"], 1);
        assert_eq!(named.0["drone_name"], "cf2");
        let mut v = named.0;
        strip_names(&mut v);
        assert_eq!(v, serde_json::to_value(&e).unwrap());
    }

    #[test]
    fn nested_indices_and_neighbour_lists_are_named_unknown_ones_are_not() {
        let mut v = serde_json::json!({
            "event": "plan",
            "robots": [{"drone": 0, "plan": {"neighbors": [0, 1, 7]}}, {"drone": 9}],
            "radios": [{"radio": 0}]
        });
        names().name_value(&mut v);
        assert_eq!(v["robots"][0]["drone_name"], "cf1");
        assert_eq!(
            v["robots"][0]["plan"]["neighbor_names"],
            serde_json::json!(["cf1", "cf2", null])
        );
        assert!(v["robots"][1].get("drone_name").is_none());
        assert_eq!(v["radios"][0]["radio_name"], "radio0");
    }
}

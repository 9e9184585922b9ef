//! The JSON form of the packets (feature `serde`): the serde impls that are not plain
//! derives, and the field helpers the derives name.
//!
//! The form is what `flockd crtp` prints and reads: an object with `"kind"` (the kind
//! name) and the packet's fields in SI units, byte strings as lowercase hex (`value_hex`,
//! `data_hex`), console text as a string, log and param types by name (`uint8`, `float`,
//! …), supervisor queries by name (or by code when unnamed), and the supervisor state as
//! `{"bitfield": u16, "flags": [names]}`.
//!
//! ```
//! # #[cfg(feature = "serde")] {
//! use firmware_protocol::wire::{Arm, Uplink, UplinkKind};
//! use serde::de::value::{Error, MapDeserializer};
//!
//! // Reading one kind from its fields (here from an in-memory map; the CLI uses JSON).
//! let fields = MapDeserializer::<_, Error>::new([("armed", true)].into_iter());
//! let packet = Uplink::deserialize_fields(UplinkKind::Arm, fields).unwrap();
//! assert_eq!(packet, Uplink::Arm(Arm { armed: true }));
//! # }
//! ```

use alloc::string::String;
use alloc::vec::Vec;
use core::fmt;

use serde::de::{self, Deserializer, MapAccess, Unexpected, Visitor};
use serde::ser::{SerializeStruct, Serializer};
use serde::{Deserialize, Serialize};

use super::log::{LogType, LogVariable};
use super::param::{ParamSetByName, ParamType, ParamValue};
use super::supervisor::{SupervisorQuery, SupervisorState};

/// `Vec<u8>` as a lowercase hex string without separators.
pub(crate) mod hex {
    use super::*;

    pub(crate) fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        let mut text = String::with_capacity(2 * bytes.len());
        for b in bytes {
            for nibble in [b >> 4, b & 0x0F] {
                text.push(char::from_digit(u32::from(nibble), 16).unwrap_or('0'));
            }
        }
        s.serialize_str(&text)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let text = String::deserialize(d)?;
        if text.len() % 2 != 0 {
            return Err(de::Error::custom("expected an even number of hex digits"));
        }
        (0..text.len())
            .step_by(2)
            .map(|i| {
                text.get(i..i + 2)
                    .and_then(|pair| u8::from_str_radix(pair, 16).ok())
                    .ok_or_else(|| de::Error::custom(format_args!("invalid hex at character {i}")))
            })
            .collect()
    }
}

/// `Vec<u8>` as text (invalid UTF-8 shown as U+FFFD; reading takes the string's bytes).
pub(crate) mod text {
    use super::*;

    pub(crate) fn serialize<S: Serializer>(bytes: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&String::from_utf8_lossy(bytes))
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        String::deserialize(d).map(String::into_bytes)
    }
}

/// [`SupervisorQuery`] as the payload of `supervisor_query`: `{"query": …}`.
pub(crate) mod query_field {
    use super::*;

    #[derive(Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct QueryField {
        query: SupervisorQuery,
    }

    pub(crate) fn serialize<S: Serializer>(
        query: &SupervisorQuery,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        QueryField { query: *query }.serialize(s)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<SupervisorQuery, D::Error> {
        QueryField::deserialize(d).map(|f| f.query)
    }
}

/// A query by name; an unnamed query by its code.
impl Serialize for SupervisorQuery {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.name() {
            Some(name) => s.serialize_str(name),
            None => s.serialize_u8(self.to_byte()),
        }
    }
}

impl<'de> Deserialize<'de> for SupervisorQuery {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct QueryVisitor;
        impl Visitor<'_> for QueryVisitor {
            type Value = SupervisorQuery;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a supervisor query name (e.g. \"state_bitfield\") or code")
            }
            fn visit_str<E: de::Error>(self, name: &str) -> Result<SupervisorQuery, E> {
                SupervisorQuery::from_name(name)
                    .ok_or_else(|| E::invalid_value(Unexpected::Str(name), &self))
            }
            fn visit_u64<E: de::Error>(self, code: u64) -> Result<SupervisorQuery, E> {
                u8::try_from(code)
                    .map(SupervisorQuery::from_byte)
                    .map_err(|_| E::invalid_value(Unexpected::Unsigned(code), &self))
            }
        }
        d.deserialize_any(QueryVisitor)
    }
}

/// `{"bitfield": u16, "flags": [names of the set bits]}`; `flags` is optional on input
/// and must then match `bitfield`.
impl Serialize for SupervisorState {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let flags: Vec<&str> = self.flag_names().collect();
        let mut state = s.serialize_struct("SupervisorState", 2)?;
        state.serialize_field("bitfield", &self.0)?;
        state.serialize_field("flags", &flags)?;
        state.end()
    }
}

impl<'de> Deserialize<'de> for SupervisorState {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct StateFields {
            bitfield: u16,
            #[serde(default)]
            flags: Option<Vec<String>>,
        }
        let fields = StateFields::deserialize(d)?;
        let state = SupervisorState(fields.bitfield);
        match fields.flags {
            Some(flags) if !flags.iter().map(String::as_str).eq(state.flag_names()) => Err(
                de::Error::custom("field `flags`: does not match `bitfield`"),
            ),
            _ => Ok(state),
        }
    }
}

const LOG_TYPES: &str = "a log type (uint8, uint16, uint32, int8, int16, int32, float, fp16)";

/// A log type by [`name`](LogType::name).
impl Serialize for LogType {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for LogType {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        LogType::from_name(&name)
            .ok_or_else(|| de::Error::invalid_value(Unexpected::Str(&name), &LOG_TYPES))
    }
}

/// The JSON form of a [`LogVariable`]: `type` is the fetch type, `storage_type` appears
/// only when it differs.
#[derive(Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct VariableFields {
    toc_id: u16,
    #[serde(rename = "type")]
    fetch: LogType,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    storage_type: Option<LogType>,
}

impl From<VariableFields> for LogVariable {
    fn from(f: VariableFields) -> Self {
        LogVariable {
            toc_id: f.toc_id,
            fetch: f.fetch,
            storage: f.storage_type.unwrap_or(f.fetch),
        }
    }
}

impl From<LogVariable> for VariableFields {
    fn from(v: LogVariable) -> Self {
        VariableFields {
            toc_id: v.toc_id,
            fetch: v.fetch,
            storage_type: (v.storage != v.fetch).then_some(v.storage),
        }
    }
}

/// `{"group", "name", "type": param type name, "value": number}`.
impl Serialize for ParamSetByName {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_struct("ParamSetByName", 4)?;
        m.serialize_field("group", &self.group)?;
        m.serialize_field("name", &self.name)?;
        m.serialize_field("type", self.value.param_type().name())?;
        match self.value {
            ParamValue::U8(x) => m.serialize_field("value", &x)?,
            ParamValue::U16(x) => m.serialize_field("value", &x)?,
            ParamValue::U32(x) => m.serialize_field("value", &x)?,
            ParamValue::U64(x) => m.serialize_field("value", &x)?,
            ParamValue::I8(x) => m.serialize_field("value", &x)?,
            ParamValue::I16(x) => m.serialize_field("value", &x)?,
            ParamValue::I32(x) => m.serialize_field("value", &x)?,
            ParamValue::I64(x) => m.serialize_field("value", &x)?,
            ParamValue::F16(bits) => m.serialize_field("value", &super::log::f16_to_f32(bits))?,
            ParamValue::F32(x) => m.serialize_field("value", &x)?,
            ParamValue::F64(x) => m.serialize_field("value", &x)?,
        }
        m.end()
    }
}

/// A JSON number before its param type is known.
#[derive(Clone, Copy)]
enum Number {
    Unsigned(u64),
    Signed(i64),
    Float(f64),
}

impl<'de> Deserialize<'de> for Number {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct NumberVisitor;
        impl Visitor<'_> for NumberVisitor {
            type Value = Number;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number")
            }
            fn visit_u64<E>(self, x: u64) -> Result<Number, E> {
                Ok(Number::Unsigned(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<Number, E> {
                Ok(Number::Signed(x))
            }
            fn visit_f64<E>(self, x: f64) -> Result<Number, E> {
                Ok(Number::Float(x))
            }
        }
        d.deserialize_any(NumberVisitor)
    }
}

const PARAM_TYPES: &str =
    "expected uint8, int8, uint16, int16, uint32, int32, uint64, int64, fp16, float or double";

/// The value of `type_name` from a JSON number; errors name the field they blame.
fn param_value<E: de::Error>(type_name: &str, value: Number) -> Result<ParamValue, E> {
    let Some(ty) = ParamType::from_name(type_name) else {
        return Err(E::custom(format_args!("field `type`: {PARAM_TYPES}")));
    };
    let int = |min: i128, max: i128| -> Result<i128, E> {
        let x = match value {
            Number::Unsigned(x) => Some(i128::from(x)),
            Number::Signed(x) => Some(i128::from(x)),
            Number::Float(_) => None,
        };
        match x {
            Some(x) if (min..=max).contains(&x) => Ok(x),
            _ => Err(E::custom(format_args!(
                "field `value`: expected an integer {min}..={max} for {type_name}"
            ))),
        }
    };
    let float = || match value {
        Number::Unsigned(x) => x as f64,
        Number::Signed(x) => x as f64,
        Number::Float(x) => x,
    };
    // The ranges make the narrowing casts exact.
    Ok(match ty {
        ParamType::U8 => ParamValue::U8(int(0, u8::MAX.into())? as u8),
        ParamType::U16 => ParamValue::U16(int(0, u16::MAX.into())? as u16),
        ParamType::U32 => ParamValue::U32(int(0, u32::MAX.into())? as u32),
        ParamType::U64 => ParamValue::U64(int(0, u64::MAX.into())? as u64),
        ParamType::I8 => ParamValue::I8(int(i8::MIN.into(), i8::MAX.into())? as i8),
        ParamType::I16 => ParamValue::I16(int(i16::MIN.into(), i16::MAX.into())? as i16),
        ParamType::I32 => ParamValue::I32(int(i32::MIN.into(), i32::MAX.into())? as i32),
        ParamType::I64 => ParamValue::I64(int(i64::MIN.into(), i64::MAX.into())? as i64),
        ParamType::F32 => {
            let x = float();
            if !(x.is_finite() && x.abs() <= f64::from(f32::MAX)) {
                return Err(E::custom("field `value`: number out of the f32 range"));
            }
            ParamValue::F32(x as f32)
        }
        ParamType::F64 => ParamValue::F64(float()),
        ParamType::F16 | ParamType::Unknown(_) => {
            return Err(E::custom(
                "field `type`: fp16 params cannot be set from JSON",
            ))
        }
    })
}

impl<'de> Deserialize<'de> for ParamSetByName {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        const FIELDS: &[&str] = &["group", "name", "type", "value"];
        struct SetByNameVisitor;
        impl<'de> Visitor<'de> for SetByNameVisitor {
            type Value = ParamSetByName;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a param_set_by_name object")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<ParamSetByName, A::Error> {
                let (mut group, mut name, mut type_name, mut value) = (None, None, None, None);
                while let Some(key) = map.next_key::<String>()? {
                    match key.as_str() {
                        "group" => group = Some(map.next_value::<String>()?),
                        "name" => name = Some(map.next_value::<String>()?),
                        "type" => type_name = Some(map.next_value::<String>()?),
                        "value" => value = Some(map.next_value::<Number>()?),
                        other => return Err(de::Error::unknown_field(other, FIELDS)),
                    }
                }
                let missing = de::Error::missing_field;
                let group = group.ok_or_else(|| missing("group"))?;
                let name = name.ok_or_else(|| missing("name"))?;
                let type_name = type_name.ok_or_else(|| missing("type"))?;
                let value = value.ok_or_else(|| missing("value"))?;
                Ok(ParamSetByName {
                    group,
                    name,
                    value: param_value(&type_name, value)?,
                })
            }
        }
        d.deserialize_struct("ParamSetByName", FIELDS, SetByNameVisitor)
    }
}

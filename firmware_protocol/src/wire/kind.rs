//! The packet tables: one list per direction from which the packet enum ([`Uplink`],
//! [`Downlink`]), its kind vocabulary ([`UplinkKind`], [`DownlinkKind`]), the kind names
//! and (with the `serde` feature) the JSON mapping are all generated.
//!
//! A kind name is the stable snake_case word that identifies a packet outside Rust: the
//! `"kind"` field of the JSON form, the packet name in recordings and logs. Every kind
//! enum is `#[non_exhaustive]`: new firmware features add kinds.
//!
//! ```
//! use firmware_protocol::wire::{Uplink, UplinkKind};
//!
//! assert_eq!(Uplink::EmergencyStop.packet_kind(), UplinkKind::EmergencyStop);
//! assert_eq!(UplinkKind::ExtPosePacked.as_str(), "ext_pose_packed");
//! assert_eq!("takeoff".parse::<UplinkKind>(), Ok(UplinkKind::Takeoff));
//! assert!("estop".parse::<UplinkKind>().is_err());
//! ```
//!
//! [`Uplink`]: super::Uplink
//! [`Downlink`]: super::Downlink
//! [`UplinkKind`]: super::UplinkKind
//! [`DownlinkKind`]: super::DownlinkKind

use alloc::string::String;
use core::fmt;

/// A kind name that is not in the table of its direction (the error of `FromStr` on
/// [`UplinkKind`](super::UplinkKind) and [`DownlinkKind`](super::DownlinkKind)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownKind {
    /// `"uplink"` or `"downlink"`.
    pub direction: &'static str,
    /// The name that was looked up.
    pub name: String,
}

impl fmt::Display for UnknownKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} packet kind {:?}", self.direction, self.name)
    }
}

#[cfg(feature = "std")]
impl std::error::Error for UnknownKind {}

/// Defines a packet enum and its kind enum from one table.
///
/// Each row is `Variant`, `Variant(Payload)` or `Variant { field: Type, .. }` followed by
/// `=> "kind_name"`. Attributes on a row go to the packet variant (its docs, serde field
/// attributes on the payload). Generated:
///
/// * the packet enum, with serde derives (`tag = "kind"`, each variant renamed to its
///   kind name) under the `serde` feature;
/// * the kind enum (`Copy`, ordered, `#[non_exhaustive]`) with `ALL`, `as_str`, `Display`,
///   `FromStr` and, under `serde`, (de)serialization as the kind name;
/// * `packet_kind()` and `kind()` on the packet enum;
/// * under `serde`, `deserialize_fields(kind, fields)`: the variant of `kind` from a map
///   of its fields alone, refusing fields it does not have (unit variants included).
macro_rules! packet_table {
    (
        $(#[$packet_meta:meta])*
        pub enum $packet:ident;
        $(#[$kind_meta:meta])*
        pub enum $kind:ident;
        direction = $direction:literal;
        {
            $(
                $(#[$variant_meta:meta])*
                $variant:ident
                $( ( $(#[$payload_meta:meta])* $payload:ty ) )?
                $( { $( $(#[$field_meta:meta])* $field:ident : $field_ty:ty ),* $(,)? } )?
                => $name:literal,
            )*
        }
    ) => {
        $(#[$packet_meta])*
        #[derive(Debug, Clone, PartialEq)]
        #[non_exhaustive]
        #[cfg_attr(
            feature = "serde",
            derive(serde::Serialize, serde::Deserialize),
            serde(tag = "kind")
        )]
        pub enum $packet {
            $(
                $(#[$variant_meta])*
                #[cfg_attr(feature = "serde", serde(rename = $name))]
                $variant
                $( ( $(#[$payload_meta])* $payload ) )?
                $( { $( $(#[$field_meta])* $field : $field_ty ),* } )?,
            )*
        }

        $(#[$kind_meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[non_exhaustive]
        pub enum $kind {
            $(
                #[doc = concat!("`", $name, "`: [`", stringify!($packet), "::", stringify!($variant), "`].")]
                $variant,
            )*
        }

        impl $kind {
            /// Every kind, in table order.
            pub const ALL: &'static [$kind] = &[$($kind::$variant),*];

            /// The kind name (snake_case, stable).
            pub const fn as_str(self) -> &'static str {
                match self {
                    $($kind::$variant => $name,)*
                }
            }
        }

        impl core::fmt::Display for $kind {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl core::str::FromStr for $kind {
            type Err = $crate::wire::kind::UnknownKind;

            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok($kind::$variant),)*
                    _ => Err($crate::wire::kind::UnknownKind {
                        direction: $direction,
                        name: alloc::string::String::from(s),
                    }),
                }
            }
        }

        #[cfg(feature = "serde")]
        impl serde::Serialize for $kind {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.as_str())
            }
        }

        #[cfg(feature = "serde")]
        impl<'de> serde::Deserialize<'de> for $kind {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let name = <alloc::string::String as serde::Deserialize>::deserialize(deserializer)?;
                name.parse().map_err(serde::de::Error::custom)
            }
        }

        impl $packet {
            /// The kind of this packet.
            pub fn packet_kind(&self) -> $kind {
                match self {
                    $($packet::$variant { .. } => $kind::$variant,)*
                }
            }

            /// The kind name of this packet (`self.packet_kind().as_str()`).
            pub fn kind(&self) -> &'static str {
                self.packet_kind().as_str()
            }
        }

        #[cfg(feature = "serde")]
        impl $packet {
            /// The packet of `kind` from a map of its fields without `"kind"` (the JSON
            /// form minus its tag). Unlike the derived `Deserialize`, fields the kind does
            /// not have are refused for every kind, and errors arise while `fields` is
            /// being read, so a path-tracking deserializer can name the field.
            pub fn deserialize_fields<'de, D: serde::Deserializer<'de>>(
                kind: $kind,
                fields: D,
            ) -> Result<Self, D::Error> {
                match kind {
                    $(
                        $kind::$variant => packet_table!(
                            @fields fields, $packet, $variant
                            $( ( $(#[$payload_meta])* $payload ) )?
                            $( { $( $(#[$field_meta])* $field : $field_ty ),* } )?
                        ),
                    )*
                }
            }
        }
    };

    (@fields $fields:ident, $packet:ident, $variant:ident) => {{
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct NoFields {}
        <NoFields as serde::Deserialize>::deserialize($fields).map(|NoFields {}| $packet::$variant)
    }};

    (@fields $fields:ident, $packet:ident, $variant:ident ( $(#[$payload_meta:meta])* $payload:ty )) => {{
        #[derive(serde::Deserialize)]
        #[serde(transparent)]
        struct Fields($(#[$payload_meta])* $payload);
        <Fields as serde::Deserialize>::deserialize($fields).map(|f| $packet::$variant(f.0))
    }};

    (@fields $fields:ident, $packet:ident, $variant:ident { $( $(#[$field_meta:meta])* $field:ident : $field_ty:ty ),* }) => {{
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Fields { $( $(#[$field_meta])* $field : $field_ty ),* }
        <Fields as serde::Deserialize>::deserialize($fields)
            .map(|f| $packet::$variant { $($field: f.$field),* })
    }};
}

pub(crate) use packet_table;

//! Precise errors inside `[mocap]`.
//!
//! `[mocap]` is an internally tagged enum (`kind` selects the system), and serde reads such
//! a table through a buffer that drops the positions of its keys: `toml` then reports any
//! mistake inside it at the `[mocap]` header, without the key. [`variant_error`] re-reads
//! the table as the struct its `kind` names, in a copy of the text where only the `kind`
//! line is blanked (every other byte keeps its offset), so the error's span points at the
//! key or value at fault in the original text.

use serde::de::DeserializeOwned;
use serde::Deserialize;
use toml_edit::ImDocument;

use crate::mocap::config::{NatnetConfig, QualisysConfig, SimMocapConfig, VrpnConfig};

/// The top level of a config with only `[mocap]` read (every other key ignored); only
/// deserialized, for its error.
#[derive(Deserialize)]
struct MocapOnly<T> {
    #[allow(dead_code)]
    mocap: T,
}

/// The error of reading `[mocap]` as its `kind`'s struct, with the text whose offsets it
/// uses (the original with `kind = …` blanked); `None` when the table reads or the kind is
/// unknown (the tag's own error is precise then).
pub(super) fn variant_error(text: &str) -> Option<(toml::de::Error, String)> {
    let doc = ImDocument::parse(text.to_string()).ok()?;
    let table = doc.get("mocap")?.as_table_like()?;
    let (key, value) = table.get_key_value("kind")?;
    let kind = value.as_str()?.to_string();
    let start = key.span()?.start;
    let end = value.span()?.end;
    let mut blanked = text.to_string();
    blanked.replace_range(start..end, &" ".repeat(end - start));
    // An inline table (`mocap = { kind = "sim", … }`) leaves a stray comma: give up there.
    blanked.parse::<toml::Table>().ok()?;
    let error = match kind.as_str() {
        "sim" => read::<SimMocapConfig>(&blanked),
        "natnet" => read::<NatnetConfig>(&blanked),
        "vrpn" => read::<VrpnConfig>(&blanked),
        "qualisys" => read::<QualisysConfig>(&blanked),
        _ => None,
    }?;
    Some((error, blanked))
}

fn read<T: DeserializeOwned>(text: &str) -> Option<toml::de::Error> {
    toml::from_str::<MocapOnly<T>>(text).err()
}

//! Config errors and warnings: what was wrong, in which file, at which key path and line.

use std::fmt;

use super::{mocap_tables, span};

/// A config that cannot be used. `Display` gives `file:line:column: key.path: message`.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// File name as given to the loader (empty when unknown).
    pub file: String,
    /// Key path such as `drones[3].uri`; empty for whole-file problems.
    pub key_path: String,
    /// 1-based line of the key in the file, when it appears there.
    pub line: Option<usize>,
    /// 1-based column.
    pub column: Option<usize>,
    pub kind: ConfigErrorKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io(String),
    /// Not valid TOML, or a value of the wrong shape (unknown key, wrong type, missing key).
    Parse(String),
    /// Well-formed but not flyable (validation).
    Invalid(String),
    /// The config could not be written back as TOML.
    Serialize(String),
}

impl ConfigErrorKind {
    pub fn message(&self) -> &str {
        match self {
            ConfigErrorKind::Io(m)
            | ConfigErrorKind::Parse(m)
            | ConfigErrorKind::Invalid(m)
            | ConfigErrorKind::Serialize(m) => m,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.file.is_empty() {
            write!(f, "{}", self.file)?;
            if let Some(line) = self.line {
                write!(f, ":{line}")?;
                if let Some(col) = self.column {
                    write!(f, ":{col}")?;
                }
            }
            write!(f, ": ")?;
        }
        if !self.key_path.is_empty() {
            write!(f, "{}: ", self.key_path)?;
        }
        write!(f, "{}", self.kind.message())
    }
}

impl std::error::Error for ConfigError {}

impl ConfigError {
    /// A validation error at `key_path`, not yet located in a file.
    pub fn invalid(key_path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            file: String::new(),
            key_path: key_path.into(),
            line: None,
            column: None,
            kind: ConfigErrorKind::Invalid(message.into()),
        }
    }

    pub(crate) fn io(file: &str, e: &std::io::Error) -> Self {
        Self {
            file: file.to_string(),
            key_path: String::new(),
            line: None,
            column: None,
            kind: ConfigErrorKind::Io(format!("cannot read config: {e}")),
        }
    }

    /// Convert a `toml` deserialization error: its span gives the line and the key path.
    pub(crate) fn from_toml(file: &str, text: &str, e: &toml::de::Error) -> Self {
        let (mut line, mut column, mut key_path) = (None, None, String::new());
        let mut whole = false;
        if let Some(range) = e.span() {
            let (l, c) = span::line_column(text, range.start);
            line = Some(l);
            column = Some(c);
            // An empty span at the start, or one over the whole text, is the top-level
            // table (or a table that is the whole file).
            whole = range.start == 0 && (range.is_empty() || range.end >= text.trim_end().len());
            if !whole {
                key_path = span::path_at_offset(text, range.start).unwrap_or_default();
            }
        }
        if key_path == "mocap" || whole {
            // `[mocap]` is read through its `kind` tag, which hides the key at fault.
            if let Some(precise) = mocap_tables::variant_error(text) {
                return Self::from_toml(file, &precise.1, &precise.0);
            }
        }
        let message = e.message().trim().to_string();
        // A missing field is reported at its table: name the field in the path too.
        if let Some(field) = missing_field(&message) {
            key_path = if key_path.is_empty() {
                field.to_string()
            } else {
                format!("{key_path}.{field}")
            };
        }
        Self {
            file: file.to_string(),
            key_path,
            line,
            column,
            kind: ConfigErrorKind::Parse(message),
        }
    }

    /// Attach the file name and, from the key path, the line and column in `text`.
    pub(crate) fn located(mut self, file: &str, text: &str) -> Self {
        self.file = file.to_string();
        if self.line.is_none() {
            if let Some(offset) = span::offset_of_path(text, &self.key_path) {
                let (l, c) = span::line_column(text, offset);
                self.line = Some(l);
                self.column = Some(c);
            }
        }
        self
    }
}

fn missing_field(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("missing field `")?;
    rest.split('`').next()
}

/// Something that flies but looks wrong; `flockd check` prints these.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Warning {
    pub key_path: String,
    pub message: String,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key_path, self.message)
    }
}

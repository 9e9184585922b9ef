//! Config texts with one value replaced, by key path (`drones[1].initial_position[2]`),
//! and the numeric leaves of a config text: the tools of the range tests.

/// One step of a key path.
enum Step<'a> {
    Key(&'a str),
    Index(usize),
}

fn steps(path: &str) -> Vec<Step<'_>> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (key, mut rest) = part.split_at(part.find('[').unwrap_or(part.len()));
        out.push(Step::Key(key));
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']').expect("unclosed index");
            out.push(Step::Index(r[..end].parse().expect("bad index")));
            rest = &r[end + 1..];
        }
    }
    out
}

const PLACEHOLDER: &str = "@@value under test@@";

/// `text` (a TOML document) with the value at `path` replaced by the raw TOML `raw`
/// (which need not be valid TOML); `None` when `path` is not in `text`.
pub fn with_raw_value(text: &str, path: &str, raw: &str) -> Option<String> {
    let mut root: toml::Value = toml::Value::Table(toml::from_str(text).ok()?);
    let mut at = &mut root;
    for step in steps(path) {
        at = match step {
            Step::Key(k) => at.as_table_mut()?.get_mut(k)?,
            Step::Index(i) => at.as_array_mut()?.get_mut(i)?,
        };
    }
    *at = toml::Value::String(PLACEHOLDER.to_string());
    let out = toml::to_string(&root).ok()?;
    Some(out.replace(&format!("\"{PLACEHOLDER}\""), raw))
}

/// The 1-based line of the value at `path` in `text` as [`with_raw_value`] writes it.
pub fn line_of_value(text: &str, path: &str) -> Option<usize> {
    let marked = with_raw_value(text, path, "@@mark@@")?;
    line_of(&marked, "@@mark@@")
}

/// The 1-based line of the first line of `text` containing `needle`.
pub fn line_of(text: &str, needle: &str) -> Option<usize> {
    text.lines().position(|l| l.contains(needle)).map(|i| i + 1)
}

/// Every numeric leaf of a TOML document: key path and whether it is an integer.
pub fn numeric_leaves(text: &str) -> Vec<(String, bool)> {
    scalar_leaves(text)
        .into_iter()
        .filter_map(|(path, v)| match v {
            toml::Value::Integer(_) => Some((path, true)),
            toml::Value::Float(_) => Some((path, false)),
            _ => None,
        })
        .collect()
}

/// Every scalar leaf (number, string, boolean, date) of a TOML document with its value.
pub fn scalar_leaves(text: &str) -> Vec<(String, toml::Value)> {
    fn walk(v: &toml::Value, path: String, out: &mut Vec<(String, toml::Value)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(v, p, out);
                }
            }
            toml::Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    walk(v, format!("{path}[{i}]"), out);
                }
            }
            scalar => out.push((path, scalar.clone())),
        }
    }
    let table: toml::Table = toml::from_str(text).expect("fixture is TOML");
    let mut out = Vec::new();
    walk(&toml::Value::Table(table), String::new(), &mut out);
    out
}

//! The pipeline file's syntax: YAML into position-carrying raw structs, and the sections
//! checked on their own (`resources:`, `remotes:`, `allow_paths:`; the `experiments:`
//! section's raw form is [`RawExperiment`]).
//!
//! Everything here keeps line:column positions so that later checks (unknown kinds, bad
//! references, params that do not fit) can point at the offending spot. Unknown keys,
//! duplicate keys and YAML syntax errors are reported by the parser with their positions.

pub mod allow_paths;
pub mod remotes;
pub mod resources;

use crate::base::pos::Pos;
use serde::Deserialize;
use serde::de::{MapAccess, Visitor};
use serde_saphyr::Spanned;
use std::fmt;
use std::marker::PhantomData;

/// An error in the pipeline file (or in a `--set` override), with its position if known.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.render())]
pub struct PipelineError {
    pub file: String,
    pub pos: Option<Pos>,
    pub message: String,
}

impl PipelineError {
    pub fn new(file: &str, pos: Option<Pos>, message: impl Into<String>) -> Self {
        PipelineError {
            file: file.to_string(),
            pos: pos.filter(|p| p.line > 0),
            message: message.into(),
        }
    }
    fn render(&self) -> String {
        match self.pos {
            Some(p) => format!("{}:{}:{}: {}", self.file, p.line, p.col, self.message),
            None => format!("{}: {}", self.file, self.message),
        }
    }
}

/// A YAML mapping that keeps declaration order and each key's and value's position.
#[derive(Debug, Clone)]
pub struct OrderedMap<V>(pub Vec<Entry<V>>);

#[derive(Debug, Clone)]
pub struct Entry<V> {
    pub key: String,
    pub key_pos: Pos,
    pub value: V,
    pub pos: Pos,
}

impl<V> Default for OrderedMap<V> {
    fn default() -> Self {
        OrderedMap(Vec::new())
    }
}

impl<V> OrderedMap<V> {
    pub fn get(&self, key: &str) -> Option<&Entry<V>> {
        self.0.iter().find(|e| e.key == key)
    }
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(|e| e.key.as_str())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V2<V>(PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for V2<V> {
            type Value = OrderedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a mapping")
            }
            fn visit_unit<E: serde::de::Error>(self) -> Result<Self::Value, E> {
                Ok(OrderedMap(Vec::new())) // `params:` with nothing after it
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(key) = map.next_key::<Spanned<String>>()? {
                    let value: Spanned<V> = map.next_value()?;
                    out.push(Entry {
                        key_pos: Pos::of(&key),
                        key: key.value,
                        pos: Pos::of(&value),
                        value: value.value,
                    });
                }
                Ok(OrderedMap(out))
            }
        }
        d.deserialize_any(V2(PhantomData))
    }
}

/// The pipeline file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPipeline {
    pub version: Spanned<u32>,
    /// A non-negative integer (checked with a clear message when the plan is built).
    pub seed: Spanned<serde_json::Value>,
    #[serde(default)]
    pub params: OrderedMap<serde_json::Value>,
    pub stages: OrderedMap<RawStage>,
    /// Declared sweeps: named grids of overrides (see [`RawExperiment`]).
    #[serde(default)]
    pub experiments: OrderedMap<RawExperiment>,
    /// Named remote caches and a default (see `remote_config`); never part of a cache key.
    #[serde(default)]
    pub remotes: OrderedMap<String>,
    /// Directories (or files) outside the workspace that file inputs may read, relative to
    /// the pipeline file's directory or absolute (see `inputs::check_confined`); never part
    /// of a cache key.
    #[serde(default)]
    pub allow_paths: Vec<Spanned<String>>,
}

/// One declared sweep as written: every combination of the `grid` values (first key
/// slowest) is a member experiment, run with those overrides (after `set`, which every
/// member shares).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawExperiment {
    /// One line for `pipeline exp list` and the report.
    #[serde(default)]
    pub doc: Option<String>,
    /// Override key (as for `--set`: `params.NAME`, `STAGE.PARAM`, `STAGE.matrix.KEY`,
    /// `seed`) → a list of values or `{range: [start, end(, step)]}`.
    pub grid: OrderedMap<serde_json::Value>,
    /// Overrides every member shares (`key: value`).
    #[serde(default)]
    pub set: OrderedMap<serde_json::Value>,
    /// Metrics to tabulate, as `STAGE.METRIC`.
    #[serde(default)]
    pub metrics: Vec<Spanned<String>>,
    /// Stages each member runs (with what they need); default: the stages of `metrics`, or
    /// every stage when no metrics are named.
    #[serde(default)]
    pub stages: Vec<Spanned<String>>,
}

/// One stage as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawStage {
    pub uses: Spanned<String>,
    #[serde(default)]
    pub params: OrderedMap<serde_json::Value>,
    #[serde(default)]
    pub inputs: OrderedMap<InputValue>,
    #[serde(default)]
    pub matrix: OrderedMap<serde_json::Value>,
    #[serde(default)]
    pub seed: Option<Spanned<serde_json::Value>>,
    /// `uses: command` only: the command line (see [`crate::kinds::command`]).
    #[serde(default)]
    pub run: Option<Spanned<String>>,
    /// `uses: command` only: run `run` with `sh -c` instead of splitting it into arguments.
    #[serde(default)]
    pub shell: Option<Spanned<bool>>,
    /// `uses: command` only: output name → the file the command writes under `outputs/`.
    #[serde(default)]
    pub outputs: OrderedMap<String>,
    /// Where and how the stage's jobs run on a cluster (see [`crate::file::resources`]); never
    /// part of the cache key.
    #[serde(default)]
    pub resources: OrderedMap<serde_json::Value>,
}

/// An input as written: one source, or a list of sources for a `many` input.
#[derive(Debug, Clone)]
pub enum InputValue {
    One(String),
    Many(Vec<String>),
}

impl<'de> Deserialize<'de> for InputValue {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = InputValue;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "an input source: STAGE.OUTPUT, a file path (with `/`), or a list of them",
                )
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<InputValue, E> {
                Ok(InputValue::One(s.to_string()))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<InputValue, A::Error> {
                let mut v = Vec::new();
                while let Some(s) = seq.next_element::<String>()? {
                    v.push(s);
                }
                Ok(InputValue::Many(v))
            }
        }
        d.deserialize_any(V)
    }
}

impl InputValue {
    pub fn texts(&self) -> Vec<&str> {
        match self {
            InputValue::One(s) => vec![s.as_str()],
            InputValue::Many(v) => v.iter().map(String::as_str).collect(),
        }
    }
    /// As written, for `dag`: "a.x" or "[a.x, b.y]".
    pub fn display(&self) -> String {
        match self {
            InputValue::One(s) => s.clone(),
            InputValue::Many(v) => format!("[{}]", v.join(", ")),
        }
    }
}

/// Parses YAML text with positions; `file` names the file in messages.
pub fn parse_yaml<T: serde::de::DeserializeOwned>(
    text: &str,
    file: &str,
) -> Result<T, PipelineError> {
    let options = serde_saphyr::options! { with_snippet: false };
    serde_saphyr::from_str_with_options::<T>(text, options).map_err(|e| {
        let pos = e.location().map(|l| Pos {
            line: l.line() as u32,
            col: l.column() as u32,
        });
        let mut message = e.to_string();
        if let Some(p) = pos {
            let suffix = format!(" at line {}, column {}", p.line, p.col);
            if let Some(stripped) = message.strip_suffix(&suffix) {
                message = stripped.to_string();
            }
        }
        let (pos, message) = plain_yaml_error(text, pos, message);
        PipelineError::new(file, pos, message)
    })
}

/// The YAML library's messages a user meets most, in the project's words: a tab in the
/// indentation (which the library may notice only at the end of the line before, in its
/// terms) at the tab itself; a duplicate key without the library's configuration hint.
fn plain_yaml_error(text: &str, pos: Option<Pos>, message: String) -> (Option<Pos>, String) {
    if message.contains("tabs ") || message.contains("a tab") {
        let from = pos.map_or(1, |p| p.line as usize);
        let tab = text
            .lines()
            .enumerate()
            .skip(from - 1)
            .take(2)
            .find_map(|(i, l)| {
                let indent = &l[..l.len() - l.trim_start().len()];
                indent.find('\t').map(|c| (i + 1, c + 1))
            });
        if let Some((line, col)) = tab {
            let at = Pos {
                line: line as u32,
                col: col as u32,
            };
            return (
                Some(at),
                "a tab in the indentation; YAML indents with spaces only".to_string(),
            );
        }
    }
    if let Some(rest) = message.strip_prefix("duplicate mapping key: ") {
        let key = rest
            .split(", set DuplicateKeyPolicy")
            .next()
            .unwrap_or(rest);
        return (
            pos,
            format!("duplicate key `{key}`: a mapping names each key once"),
        );
    }
    (pos, message)
}

/// Parses one `--set` value as a YAML scalar or flow value (`3`, `0.5`, `[1, 2]`, `abc`).
/// Text that does not parse is a plain string, except text that opens a flow list or
/// mapping (`[`, `{`) or a quote: that is meant as YAML, and its syntax error is returned.
pub fn parse_override_value(text: &str) -> Result<serde_json::Value, String> {
    if text.trim().is_empty() {
        return Ok(serde_json::Value::String(String::new()));
    }
    match parse_yaml::<serde_json::Value>(text, "--set") {
        Ok(v) => Ok(v),
        Err(e) if text.trim_start().starts_with(['[', '{', '"', '\'']) => Err(format!(
            "the value `{text}` is not valid YAML: {}",
            e.message
        )),
        Err(_) => Ok(serde_json::Value::String(text.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_and_order_are_kept() {
        let text = "version: 1\nseed: 7\nstages:\n  zeta:\n    uses: a\n  alpha:\n    uses: b\n    params:\n      x: 1\n";
        let p: RawPipeline = parse_yaml(text, "p.yaml").unwrap();
        assert_eq!(p.stages.keys().collect::<Vec<_>>(), ["zeta", "alpha"]);
        assert_eq!(p.stages.0[1].key_pos, Pos { line: 6, col: 3 });
        assert_eq!(
            p.stages.0[1].value.params.0[0].pos,
            Pos { line: 9, col: 10 }
        );
    }

    #[test]
    fn unknown_keys_are_errors_with_positions() {
        let text = "version: 1\nseed: 7\nstages:\n  a:\n    uses: a\n    parms: {}\n";
        let e = parse_yaml::<RawPipeline>(text, "p.yaml").unwrap_err();
        assert_eq!(e.pos, Some(Pos { line: 6, col: 5 }));
        assert!(
            e.to_string()
                .starts_with("p.yaml:6:5: unknown field `parms`"),
            "{e}"
        );
    }

    #[test]
    fn duplicate_stage_names_are_errors() {
        let text = "version: 1\nseed: 7\nstages:\n  a:\n    uses: a\n  a:\n    uses: b\n";
        let e = parse_yaml::<RawPipeline>(text, "p.yaml").unwrap_err();
        assert!(e.message.contains("duplicate"), "{e}");
        assert_eq!(e.pos.map(|p| p.line), Some(6));
    }

    #[test]
    fn override_values_are_yaml() {
        let v = |t| parse_override_value(t).unwrap();
        assert_eq!(v("3"), serde_json::json!(3));
        assert_eq!(v("0.5"), serde_json::json!(0.5));
        assert_eq!(v("[1, 2]"), serde_json::json!([1, 2]));
        assert_eq!(v("abc"), serde_json::json!("abc"));
        assert_eq!(v("{a: 1}"), serde_json::json!({"a": 1}));
        let e = parse_override_value("[1,").unwrap_err();
        assert!(e.contains("`[1,` is not valid YAML"), "{e}");
    }
}

#[cfg(test)]
mod json_in_yaml_tests {
    #[test]
    fn compact_json_is_yaml_flow() {
        let v: serde_json::Value =
            super::parse_yaml("{\"a\":1,\"b\":[1.5,\"x\"],\"c\":{\"d\":null}}", "t").unwrap();
        assert_eq!(
            v,
            serde_json::json!({"a": 1, "b": [1.5, "x"], "c": {"d": null}})
        );
        let v: serde_json::Value = super::parse_yaml("\"a\\\"b\\\\c\\u00e9\\n\"", "t").unwrap();
        assert_eq!(v, serde_json::json!("a\"b\\cé\n"));
    }
}

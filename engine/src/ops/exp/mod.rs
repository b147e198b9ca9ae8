//! `pipeline exp ...` below the command line: the rows of `exp list` / `exp show`
//! ([`rows`]), the comparison of `exp diff` ([`diff`]) and the data that `exp plot` draws
//! ([`plot`]), each as a typed report. Running a sweep is [`crate::ops::sweep`], promoting
//! an experiment [`crate::ops::promote`].

pub mod diff;
pub mod plot;
pub mod rows;

use serde_json::Value;
use std::collections::BTreeMap;

/// Overrides `KEY=VALUE` as key → value (the value parsed as YAML, else kept as text).
pub fn override_map(overrides: &[String]) -> BTreeMap<String, Value> {
    overrides
        .iter()
        .filter_map(|o| {
            let (k, v) = o.split_once('=')?;
            Some((
                k.trim().to_string(),
                crate::file::parse_override_value(v)
                    .unwrap_or_else(|_| Value::String(v.to_string())),
            ))
        })
        .collect()
}

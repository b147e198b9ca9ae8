//! A `command` instance's params as the run reads them ([`CommandParams`]), its timeout
//! ([`parse_timeout`]) and the digest that stands in the lock for an `env:` value
//! ([`env_digest`]).

use crate::base::canonical::Digest;
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::time::Duration;

/// The params a `command` instance runs with (after the plan has added `run`, `shell`,
/// `outputs` and the digests of `env`).
#[derive(Debug, Clone, Deserialize)]
pub struct CommandParams {
    pub run: String,
    #[serde(default)]
    pub shell: bool,
    /// Output name → file name under `outputs/`.
    pub outputs: BTreeMap<String, String>,
    /// Seconds, or a duration like `90s`, `5m`, `1h` (default 10 minutes).
    #[serde(default)]
    pub timeout: Option<Value>,
    /// Variable name → digest of its value when planned (null: unset).
    #[serde(default)]
    pub env: BTreeMap<String, Option<String>>,
    /// The output whose JSON object of numbers becomes the stage's metrics
    /// ([`super::metrics`]).
    #[serde(default)]
    pub metrics: Option<String>,
    /// The Python environment the command runs in, with the digest of its installed
    /// distributions when planned ([`super::env`]).
    #[serde(default)]
    pub venv: Option<super::env::VenvParam>,
    /// Variables passed through as they are; their values never enter the key
    /// ([`super::env`]).
    #[serde(default)]
    pub pass_env: Vec<String>,
    /// Anything else, for `{params.NAME}`.
    #[serde(flatten)]
    pub rest: BTreeMap<String, Value>,
}

/// Whether `params` are plainly valid: each field the check reads is of the one shape the plan
/// writes (`run` a string, `outputs` an object of strings, `pass_env` an array of strings, and
/// so on) and passes the same checks as [`CommandParams`] would. This reads the JSON in place;
/// decoding into [`CommandParams`] through `serde_path_to_error`, with the flattened map of
/// the other params, cost about ten times as much per instance. `false` says only "not
/// plainly": anything unusual (a `null` where a default applies, `venv` as an array) is left
/// to the decoder, which accepts it or names the field, so the messages are the decoder's.
pub fn plainly_valid(params: &Value) -> bool {
    let Some(m) = params.as_object() else {
        return false;
    };
    let is_str = |v: &Value| v.is_string();
    let str_map = |v: &Value, nulls: bool| {
        v.as_object()
            .is_some_and(|o| o.values().all(|x| x.is_string() || (nulls && x.is_null())))
    };
    let (Some(Value::String(run)), Some(Value::Object(outputs))) = (m.get("run"), m.get("outputs"))
    else {
        return false;
    };
    let fields_ok = m.get("shell").is_none_or(Value::is_boolean)
        && outputs.values().all(is_str)
        && m.get("timeout").is_none_or(|t| parse_timeout(t).is_ok())
        && m.get("env").is_none_or(|e| str_map(e, true))
        && m.get("venv").is_none_or(|v| {
            v.as_object().is_some_and(|o| {
                o.get("path").is_some_and(is_str) && o.get("packages").is_some_and(is_str)
            })
        });
    if !fields_ok || !super::words::splits(run) {
        return false;
    }
    let outputs_ok = outputs.values().all(|f| {
        f.as_str()
            .is_some_and(|f| crate::base::names::is_plain_file_name(super::tree::file_of(f)))
    });
    let pass_env_ok = m.get("pass_env").is_none_or(|p| {
        p.as_array().is_some_and(|a| {
            a.iter().all(|v| {
                v.as_str().is_some_and(|v| {
                    super::env::is_variable_name(v) && !super::env::ENGINE_VARS.contains(&v)
                })
            })
        })
    });
    let metrics_ok = match m.get("metrics") {
        None => true,
        Some(Value::String(name)) => outputs.contains_key(name),
        Some(_) => false,
    };
    outputs_ok && pass_env_ok && metrics_ok
}

/// The longest timeout: a year is more than any stage needs, and `Instant + timeout` must not
/// overflow (1e20 s would panic).
pub const MAX_TIMEOUT: Duration = Duration::from_secs(365 * 86_400);

/// Parses a timeout: a number of seconds, or `N`, `Ns`, `Nm`, `Nh`.
pub fn parse_timeout(v: &Value) -> Result<Duration, String> {
    let secs = match v {
        Value::Number(n) => n.as_f64().unwrap_or(-1.0),
        Value::String(s) => {
            let s = s.trim();
            let (num, mul) = if let Some(x) = s.strip_suffix("ms") {
                (x, 0.001)
            } else if let Some(x) = s.strip_suffix('s') {
                (x, 1.0)
            } else if let Some(x) = s.strip_suffix('m') {
                (x, 60.0)
            } else if let Some(x) = s.strip_suffix('h') {
                (x, 3600.0)
            } else {
                (s, 1.0)
            };
            num.trim().parse::<f64>().map(|n| n * mul).unwrap_or(-1.0)
        }
        _ => -1.0,
    };
    if !(secs > 0.0 && secs.is_finite()) {
        return Err(format!(
            "timeout {v}: expected seconds or a duration like 90s, 5m, 1h"
        ));
    }
    match Duration::try_from_secs_f64(secs) {
        Ok(d) if d <= MAX_TIMEOUT => Ok(d),
        _ => Err(format!(
            "timeout {v}: at most {} days",
            MAX_TIMEOUT.as_secs() / 86_400
        )),
    }
}

/// The digest recorded for an environment variable's value.
pub fn env_digest(value: &str) -> String {
    Digest::of(value.as_bytes()).hex()[..16].to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn timeouts() {
        assert_eq!(parse_timeout(&json!(60)).unwrap(), Duration::from_secs(60));
        assert_eq!(
            parse_timeout(&json!("90s")).unwrap(),
            Duration::from_secs(90)
        );
        assert_eq!(
            parse_timeout(&json!("2m")).unwrap(),
            Duration::from_secs(120)
        );
        assert!(parse_timeout(&json!("soon")).is_err());
        assert!(parse_timeout(&json!(0)).is_err());
        // Too large for a Duration (or for any deadline): an error, not a panic.
        for huge in [json!(1e20), json!("1e300h"), json!(f64::MAX)] {
            let e = parse_timeout(&huge).unwrap_err();
            assert!(e.contains("at most 365 days"), "{e}");
        }
    }
}

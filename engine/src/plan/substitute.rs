//! `${params.NAME}`, `${matrix.KEY}` and `${experiments.SWEEP.FIELD}` references in the
//! pipeline file's values: a string that is one reference takes the referenced value with its
//! type, a reference inside a longer string substitutes its text.

use super::sweep::SweepValues;
use crate::base::names::nearest;
use serde_json::Value;
use std::collections::BTreeMap;

/// What references resolve to while one stage (or one of its instances) is resolved.
pub(super) struct Scope<'a> {
    /// The shared params.
    pub shared: &'a BTreeMap<&'a str, &'a Value>,
    /// The instance's matrix point (None for a plain stage, or before the point is known).
    pub point: Option<&'a Vec<(String, Value)>>,
    /// The stage, for messages.
    pub stage: &'a str,
    /// `${experiments.NAME.FIELD}` values.
    pub sweeps: &'a SweepValues,
}

impl Scope<'_> {
    fn lookup(&self, reference: &str) -> Result<Value, String> {
        match reference.split_once('.') {
            Some(("params", name)) => {
                if let Some(v) = self.shared.get(name)
                    && let Some(start) = v.to_string().find("${")
                {
                    let text = v.to_string();
                    let inner = text[start..].split('}').next().unwrap_or("");
                    return Err(format!(
                        "shared param `{name}` holds `{inner}}}`, which is not substituted: shared params are literal values (and a pipeline file does not read environment variables); give the value with `--set params.{name}=...`"
                    ));
                }
                self.shared.get(name).map(|v| (*v).clone()).ok_or_else(|| {
                    let valid: Vec<_> = self.shared.keys().map(|k| format!("`{k}`")).collect();
                    let hint = nearest(name, self.shared.keys().copied())
                        .map(|c| format!(" (did you mean `{c}`?)"))
                        .unwrap_or_default();
                    format!(
                        "unknown reference `${{{reference}}}`{hint}; shared params: {}",
                        if valid.is_empty() {
                            "none".into()
                        } else {
                            valid.join(", ")
                        }
                    )
                })
            }
            Some(("matrix", name)) => {
                let Some(point) = self.point else {
                    return Err(format!(
                        "`${{{reference}}}` used in stage `{}`, which has no matrix",
                        self.stage
                    ));
                };
                point
                    .iter()
                    .find(|(k, _)| k == name)
                    .map(|(_, v)| v.clone())
                    .ok_or_else(|| {
                        let valid: Vec<_> = point.iter().map(|(k, _)| format!("`{k}`")).collect();
                        format!(
                            "unknown reference `${{{reference}}}`; matrix keys: {}",
                            valid.join(", ")
                        )
                    })
            }
            Some(("experiments", rest)) => super::sweep::lookup(self.sweeps, rest)
                .map_err(|e| format!("`${{{reference}}}`: {e}")),
            Some(("env", var)) => Err(format!(
                "`${{{reference}}}`: a pipeline file does not read environment variables (its results would depend on the machine); declare a shared param and give the value with `--set params.NAME=...`, or list `{var}` under a command stage's `env:`"
            )),
            _ => Err(format!(
                "unknown reference `${{{reference}}}`; write ${{params.NAME}}, ${{matrix.KEY}} or ${{experiments.SWEEP.FIELD}}"
            )),
        }
    }
}

/// Substitutes `${params.x}` / `${matrix.x}` references in strings inside `v`. A string that
/// is exactly one reference takes the referenced value with its type; a reference inside a
/// longer string substitutes its text.
pub(super) fn substitute(v: &Value, scope: &Scope) -> Result<Value, String> {
    Ok(match v {
        Value::String(s) => {
            if !s.contains("${") {
                return Ok(v.clone());
            }
            if let Some(inner) = s.strip_prefix("${").and_then(|r| r.strip_suffix('}'))
                && !inner.contains(['{', '}', '$'])
            {
                return scope.lookup(inner.trim());
            }
            let mut out = String::new();
            let mut rest = s.as_str();
            while let Some(start) = rest.find("${") {
                out.push_str(&rest[..start]);
                let after = &rest[start + 2..];
                let end = after
                    .find('}')
                    .ok_or_else(|| format!("unterminated reference in `{s}` (missing `}}`)"))?;
                match scope.lookup(after[..end].trim())? {
                    Value::String(t) => out.push_str(&t),
                    other => out.push_str(&other.to_string()),
                }
                rest = &after[end + 1..];
            }
            out.push_str(rest);
            Value::String(out)
        }
        Value::Array(a) => Value::Array(
            a.iter()
                .map(|x| substitute(x, scope))
                .collect::<Result<_, _>>()?,
        ),
        Value::Object(m) => Value::Object(
            m.iter()
                .map(|(k, x)| Ok((k.clone(), substitute(x, scope)?)))
                .collect::<Result<_, String>>()?,
        ),
        _ => v.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn substitution_keeps_types_for_whole_values() {
        let eta = json!(5);
        let f = json!("datasets/a.tsv");
        let shared: BTreeMap<&str, &Value> = [("eta", &eta), ("f", &f)].into_iter().collect();
        let point = vec![("trial".to_string(), json!(7))];
        let sweeps = SweepValues::new();
        let scope = Scope {
            shared: &shared,
            point: Some(&point),
            stage: "s",
            sweeps: &sweeps,
        };
        assert_eq!(
            substitute(&json!("${params.eta}"), &scope).unwrap(),
            json!(5)
        );
        assert_eq!(
            substitute(&json!("${matrix.trial}"), &scope).unwrap(),
            json!(7)
        );
        assert_eq!(
            substitute(&json!("run-${matrix.trial}-${params.f}"), &scope).unwrap(),
            json!("run-7-datasets/a.tsv")
        );
        assert_eq!(
            substitute(&json!({"a": ["${params.eta}"]}), &scope).unwrap(),
            json!({"a": [5]})
        );
        assert!(
            substitute(&json!("${params.etaa}"), &scope)
                .unwrap_err()
                .contains("did you mean `eta`")
        );
        assert!(substitute(&json!("${x.y}"), &scope).is_err());
        assert!(
            substitute(&json!("a${params.eta"), &scope)
                .unwrap_err()
                .contains("unterminated")
        );
    }
}

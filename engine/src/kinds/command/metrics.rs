//! A `command` stage's metrics: `params: {metrics: OUTPUT}` names one of its declared
//! outputs, a JSON object of numbers the program writes; each number becomes a metric of the
//! stage, exactly as a compiled kind records one with `ctx.metric` (so it reaches the lock's
//! `metrics` output, `pipeline metrics`, `exp show`, `exp diff`, `exp plot` and sweep
//! tables). Nested objects flatten to dotted names (`{"val": {"acc": 0.9}}` gives
//! `val.acc`). Anything else (a string, a boolean, null, a list, a non-finite number, a top
//! level that is not an object) fails the stage naming the file and the key.

use serde_json::Value;
use std::collections::BTreeMap;

/// The metrics in `bytes` (the output file `file`), flattened, or the message naming what
/// is not a number.
pub fn parse_metrics(file: &str, bytes: &[u8]) -> Result<BTreeMap<String, f64>, String> {
    let value: Value = serde_json::from_slice(bytes).map_err(|e| {
        format!("metrics file outputs/{file} is not JSON ({e}); write an object of numbers, e.g. {{\"acc\": 0.9}}")
    })?;
    let Value::Object(map) = value else {
        return Err(format!(
            "metrics file outputs/{file} holds {}, not an object of numbers (e.g. {{\"acc\": 0.9}})",
            kind_of(&value)
        ));
    };
    let mut out = BTreeMap::new();
    flatten(file, "", &map, &mut out)?;
    Ok(out)
}

fn flatten(
    file: &str,
    prefix: &str,
    map: &serde_json::Map<String, Value>,
    out: &mut BTreeMap<String, f64>,
) -> Result<(), String> {
    for (key, v) in map {
        let name = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        if key.is_empty() || key.contains('.') {
            return Err(format!(
                "metrics file outputs/{file}: key `{name}` must be a non-empty name without `.` (nested objects make the dotted names)"
            ));
        }
        match v {
            Value::Object(inner) => flatten(file, &name, inner, out)?,
            Value::Number(n) => match n.as_f64().filter(|x| x.is_finite()) {
                Some(x) => {
                    out.insert(name, x);
                }
                None => {
                    return Err(format!(
                        "metrics file outputs/{file}: key `{name}` is {n}, not a finite number"
                    ));
                }
            },
            other => {
                return Err(format!(
                    "metrics file outputs/{file}: key `{name}` is {}, not a number",
                    kind_of(other)
                ));
            }
        }
    }
    Ok(())
}

fn kind_of(v: &Value) -> String {
    match v {
        Value::Null => "null".into(),
        Value::Bool(b) => format!("the boolean {b}"),
        Value::String(s) => format!("the string {s:?}"),
        Value::Array(_) => "a list".into(),
        Value::Number(n) => format!("the number {n}"),
        Value::Object(_) => "an object".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_objects_flatten_and_anything_but_a_number_is_refused() {
        let m = parse_metrics(
            "m.json",
            br#"{"acc": 0.5, "val": {"loss": 2, "f1": {"macro": 0.25}}}"#,
        )
        .unwrap();
        let want: BTreeMap<String, f64> = [("acc", 0.5), ("val.f1.macro", 0.25), ("val.loss", 2.0)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        assert_eq!(m, want);
        let e = parse_metrics("m.json", br#"{"acc": "high"}"#).unwrap_err();
        assert!(
            e.contains("outputs/m.json") && e.contains("`acc`") && e.contains("string"),
            "{e}"
        );
        let e = parse_metrics("m.json", br#"{"v": {"ok": true}}"#).unwrap_err();
        assert!(e.contains("`v.ok`") && e.contains("boolean"), "{e}");
        let e = parse_metrics("m.json", b"[1, 2]").unwrap_err();
        assert!(e.contains("a list, not an object"), "{e}");
        assert!(
            parse_metrics("m.json", b"{nope")
                .unwrap_err()
                .contains("not JSON")
        );
        assert!(parse_metrics("m.json", br#"{"a.b": 1}"#).is_err());
        assert_eq!(parse_metrics("m.json", b"{}").unwrap(), BTreeMap::new());
    }
}

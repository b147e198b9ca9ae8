//! Matrix stages: an axis's values (a list, or `{range: [start, end(, step)]}`), every
//! point of the matrix (first key slowest) and the instance label of a point.

use serde_json::Value;

/// A matrix: each key with its values, in declaration order.
pub type Axes = Vec<(String, Vec<Value>)>;

/// A matrix axis: a list of values, or `{range: [start, end]}` / `{range: [start, end, step]}`
/// (integers, end excluded).
pub fn matrix_values(v: &Value) -> Result<Vec<Value>, String> {
    let values = match v {
        Value::Array(a) => a.clone(),
        Value::Object(m) if m.len() == 1 && m.contains_key("range") => {
            let r = m["range"]
                .as_array()
                .map(|a| a.iter().map(Value::as_i64).collect::<Option<Vec<_>>>());
            let Some(Some(r)) = r else {
                return Err(
                    "range must be a list of integers [start, end] or [start, end, step]".into(),
                );
            };
            let (start, end, step) = match r.as_slice() {
                [a, b] => (*a, *b, 1),
                [a, b, s] => (*a, *b, *s),
                _ => return Err("range must be [start, end] or [start, end, step]".into()),
            };
            if step <= 0 {
                return Err(format!("range step must be positive, found {step}"));
            }
            if end.saturating_sub(start) / step > 1_000_000 {
                return Err("range has more than 1,000,000 values".into());
            }
            (start..end)
                .step_by(step as usize)
                .map(Value::from)
                .collect()
        }
        _ => {
            return Err(format!(
                "expected a list of values or {{range: [start, end]}}, found {v}"
            ));
        }
    };
    if values.is_empty() {
        return Err("no values".into());
    }
    let mut seen = std::collections::HashSet::with_capacity(values.len());
    for x in &values {
        // Compact JSON text is unique per value (object keys are sorted).
        if !seen.insert(x.to_string()) {
            return Err(format!("value {x} appears twice"));
        }
    }
    Ok(values)
}

/// All points of the matrix, first key slowest.
pub fn expand_matrix(axes: &[(String, Vec<Value>)]) -> Vec<Vec<(String, Value)>> {
    let mut points: Vec<Vec<(String, Value)>> = vec![Vec::new()];
    for (key, values) in axes {
        points = points
            .into_iter()
            .flat_map(|p| {
                values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push((key.clone(), v.clone()));
                    q
                })
            })
            .collect();
    }
    points
}

/// "stage" or "stage[k=v,k2=v2]"; values as compact JSON, strings bare.
pub fn instance_label(stage: &str, point: &[(String, Value)]) -> String {
    if point.is_empty() {
        return stage.to_string();
    }
    let parts: Vec<String> = point
        .iter()
        .map(|(k, v)| match v {
            Value::String(s) => format!("{k}={s}"),
            other => format!("{k}={other}"),
        })
        .collect();
    format!("{stage}[{}]", parts.join(","))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn matrix_expands_first_key_slowest() {
        let axes = vec![
            ("a".to_string(), vec![json!(1), json!(2)]),
            ("b".to_string(), vec![json!("x"), json!("y"), json!("z")]),
        ];
        let labels: Vec<String> = expand_matrix(&axes)
            .iter()
            .map(|p| instance_label("s", p))
            .collect();
        assert_eq!(
            labels,
            [
                "s[a=1,b=x]",
                "s[a=1,b=y]",
                "s[a=1,b=z]",
                "s[a=2,b=x]",
                "s[a=2,b=y]",
                "s[a=2,b=z]"
            ]
        );
    }

    #[test]
    fn matrix_size_is_the_product_of_axis_lengths() {
        let axes = vec![
            (
                "e".to_string(),
                matrix_values(&json!([0.0, 0.05, 0.1])).unwrap(),
            ),
            (
                "t".to_string(),
                matrix_values(&json!({"range": [0, 100]})).unwrap(),
            ),
        ];
        let points = expand_matrix(&axes);
        assert_eq!(points.len(), 300);
        assert_eq!(instance_label("f", &points[101]), "f[e=0.05,t=1]");
        assert_eq!(instance_label("f", &points[299]), "f[e=0.1,t=99]");
    }

    #[test]
    fn ranges() {
        assert_eq!(
            matrix_values(&json!({"range": [0, 3]})).unwrap(),
            vec![json!(0), json!(1), json!(2)]
        );
        assert_eq!(
            matrix_values(&json!({"range": [0, 10, 4]})).unwrap(),
            vec![json!(0), json!(4), json!(8)]
        );
        assert!(matrix_values(&json!({"range": [3, 3]})).is_err());
        assert!(matrix_values(&json!([1, 1])).is_err());
        assert!(matrix_values(&json!({"range": [0, 3, 0]})).is_err());
    }
}

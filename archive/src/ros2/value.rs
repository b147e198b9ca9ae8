//! A decoded ROS 2 message as plain data: every field by name in definition order, so that
//! an import can pick fields by path (`twist.linear.x`, `poses.0.position.x`) and an export
//! can build a message from its values.

use std::fmt;

/// One value of a message field.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Bool(bool),
    /// int8 to int64, and `char` (read signed, as the reference decoder reads it).
    Int(i64),
    /// byte, uint8 to uint64.
    UInt(u64),
    /// float32 (widened exactly) and float64.
    Float(f64),
    String(String),
    /// A fixed array or sequence.
    Array(Vec<Value>),
    /// A nested message: its fields in definition order.
    Message(Vec<(String, Value)>),
}

impl Value {
    /// The field `name` of a message value.
    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Message(fields) => fields.iter().find(|(n, _)| n == name).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The value at a dotted path: field names, and element indexes for arrays
    /// (`pairs.1.value`). The empty path is the value itself.
    pub fn at_path(&self, path: &str) -> Option<&Value> {
        if path.is_empty() {
            return Some(self);
        }
        path.split('.').try_fold(self, |v, part| match v {
            Value::Array(items) => part.parse::<usize>().ok().and_then(|i| items.get(i)),
            _ => v.field(part),
        })
    }

    /// The value as a number, if it is one (integers convert to the nearest f64).
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Int(i) => Some(*i as f64),
            Value::UInt(u) => Some(*u as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }

    /// What kind of value this is, for messages that say what was found instead.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Bool(_) => "a bool",
            Value::Int(_) => "a signed integer",
            Value::UInt(_) => "an unsigned integer",
            Value::Float(_) => "a float",
            Value::String(_) => "a string",
            Value::Array(_) => "an array",
            Value::Message(_) => "a message",
        }
    }

    /// The value as JSON (object keys sorted; non-finite floats as the strings `NaN`,
    /// `Infinity`, `-Infinity`, as the project's JSON files write them).
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value as J;
        match self {
            Value::Bool(b) => J::Bool(*b),
            Value::Int(i) => J::from(*i),
            Value::UInt(u) => J::from(*u),
            Value::Float(f) => serde_json::Number::from_f64(*f).map_or_else(
                || {
                    J::String(
                        if f.is_nan() {
                            "NaN"
                        } else if *f > 0.0 {
                            "Infinity"
                        } else {
                            "-Infinity"
                        }
                        .into(),
                    )
                },
                J::Number,
            ),
            Value::String(s) => J::String(s.clone()),
            Value::Array(items) => J::Array(items.iter().map(Value::to_json).collect()),
            Value::Message(fields) => J::Object(
                fields
                    .iter()
                    .map(|(n, v)| (n.clone(), v.to_json()))
                    .collect(),
            ),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.to_json())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_walk_fields_and_array_indexes() {
        let v = Value::Message(vec![
            ("a".into(), Value::Int(-1)),
            (
                "pairs".into(),
                Value::Array(vec![Value::Message(vec![("x".into(), Value::Float(0.5))])]),
            ),
        ]);
        assert_eq!(v.at_path("a"), Some(&Value::Int(-1)));
        assert_eq!(v.at_path("pairs.0.x").and_then(Value::as_f64), Some(0.5));
        assert_eq!(v.at_path("pairs.1.x"), None);
        assert_eq!(v.at_path("b"), None);
        assert_eq!(v.at_path(""), Some(&v));
        assert_eq!(v.to_json().to_string(), r#"{"a":-1,"pairs":[{"x":0.5}]}"#);
    }
}

//! The JSON Schema of a kind's params, read from its serde `Deserialize` impl rather than
//! written by hand: a tracing deserializer follows one path into the params type (a struct
//! field, a list element, a map value) and records what the type asks for there
//! (`deserialize_f64`, `deserialize_struct` with its field names, ...). Exploring every path
//! from the root gives the whole shape: struct fields (closed, since params structs deny
//! unknown fields), lists, maps, enums' variant names and leaf types. What a custom impl or an
//! untagged enum reads with `deserialize_any` stays unconstrained (`{}`), so the schema never
//! rejects what the kind accepts; which fields are required is not visible this way, so none
//! is. Every non-string value may also be a whole-string reference (`${params.eta}`), which
//! the plan substitutes with its type.

use serde::de::{self, DeserializeOwned, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde_json::{Value, json};
use std::cell::RefCell;

/// How deep the exploration goes (params are a few levels deep; a recursive type stops here).
const MAX_DEPTH: usize = 8;

/// What the type asked for at the end of a path.
#[derive(Debug, Clone, PartialEq)]
enum Shape {
    Bool,
    Integer { unsigned: bool },
    Number,
    String,
    Null,
    Seq,
    Tuple(usize),
    Map,
    Struct(&'static [&'static str]),
    Enum(&'static [&'static str]),
    Any,
}

/// One step of a path from the params' root.
#[derive(Debug, Clone)]
enum Step {
    Field(&'static str),
    Element,
    Value,
}

/// The JSON Schema (draft 2020-12 keywords) of `T`'s deserialized form; `$ref`s point at
/// `#/$defs/substitution`, which the caller's document defines (see [`SUBSTITUTION`]).
pub fn params_schema<T: DeserializeOwned>() -> Value {
    schema_at::<T>(&mut Vec::new())
}

/// The schema of a whole-string reference, `${...}`, for `$defs/substitution`.
pub fn substitution_schema() -> Value {
    json!({
        "type": "string",
        "pattern": "^\\$\\{[^}]+\\}$",
        "description": "a reference (${params.NAME}, ${matrix.KEY}, ${experiments.SWEEP.FIELD}) the plan replaces with the value it names"
    })
}

/// Where the reference schema lives in the document that embeds params schemas.
pub const SUBSTITUTION: &str = "#/$defs/substitution";

fn schema_at<T: DeserializeOwned>(path: &mut Vec<Step>) -> Value {
    let shape = trace::<T>(path);
    let plain = match shape {
        Shape::String => return json!({"type": "string"}),
        Shape::Any => return json!({}),
        Shape::Bool => json!({"type": "boolean"}),
        Shape::Integer { unsigned: true } => json!({"type": "integer", "minimum": 0}),
        Shape::Integer { unsigned: false } => json!({"type": "integer"}),
        Shape::Number => json!({"type": "number"}),
        Shape::Null => json!({"type": "null"}),
        Shape::Tuple(n) => json!({"type": "array", "minItems": n, "maxItems": n}),
        Shape::Seq => {
            let items = nested::<T>(path, Step::Element);
            json!({"type": "array", "items": items})
        }
        Shape::Map => {
            let values = nested::<T>(path, Step::Value);
            json!({"type": "object", "additionalProperties": values})
        }
        Shape::Struct(fields) => {
            let mut properties = serde_json::Map::new();
            for f in fields {
                properties.insert(f.to_string(), nested::<T>(path, Step::Field(f)));
            }
            json!({"type": "object", "properties": properties, "additionalProperties": false})
        }
        Shape::Enum(variants) => json!({"anyOf": [
            {"enum": variants},
            {"type": "object", "minProperties": 1, "maxProperties": 1,
             "propertyNames": {"enum": variants}}
        ]}),
    };
    json!({"anyOf": [plain, {"$ref": SUBSTITUTION}]})
}

/// The schema one step further down `path` (unconstrained past [`MAX_DEPTH`]).
fn nested<T: DeserializeOwned>(path: &mut Vec<Step>, step: Step) -> Value {
    if path.len() >= MAX_DEPTH {
        return json!({});
    }
    path.push(step);
    let schema = schema_at::<T>(path);
    path.pop();
    schema
}

/// Deserializes `T` from a tracer that follows `path` and records what is asked at its end.
fn trace<T: DeserializeOwned>(path: &[Step]) -> Shape {
    let seen = RefCell::new(None);
    let _ = T::deserialize(Tracer { path, seen: &seen });
    seen.into_inner().unwrap_or(Shape::Any)
}

/// The error that ends every trace (the value is never built).
#[derive(Debug)]
struct Traced;

impl std::fmt::Display for Traced {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("traced")
    }
}

impl std::error::Error for Traced {}

impl de::Error for Traced {
    fn custom<M: std::fmt::Display>(_: M) -> Self {
        Traced
    }
}

struct Tracer<'p, 's> {
    path: &'p [Step],
    seen: &'s RefCell<Option<Shape>>,
}

impl Tracer<'_, '_> {
    /// At the end of the path: remember `shape` and stop. Before it: the type asked for a leaf
    /// where the path goes on, so nothing is known there.
    fn leaf<V>(self, shape: Shape) -> Result<V, Traced> {
        if self.path.is_empty() {
            *self.seen.borrow_mut() = Some(shape);
        }
        Err(Traced)
    }
}

macro_rules! leaves {
    ($de:lifetime; $($method:ident => $shape:expr),* $(,)?) => {
        $(fn $method<V: Visitor<$de>>(self, _: V) -> Result<V::Value, Traced> {
            self.leaf($shape)
        })*
    };
}

impl<'de> de::Deserializer<'de> for Tracer<'_, '_> {
    type Error = Traced;

    leaves! {
        'de;
        deserialize_any => Shape::Any,
        deserialize_ignored_any => Shape::Any,
        deserialize_bytes => Shape::Any,
        deserialize_byte_buf => Shape::Any,
        deserialize_bool => Shape::Bool,
        deserialize_i8 => Shape::Integer { unsigned: false },
        deserialize_i16 => Shape::Integer { unsigned: false },
        deserialize_i32 => Shape::Integer { unsigned: false },
        deserialize_i64 => Shape::Integer { unsigned: false },
        deserialize_i128 => Shape::Integer { unsigned: false },
        deserialize_u8 => Shape::Integer { unsigned: true },
        deserialize_u16 => Shape::Integer { unsigned: true },
        deserialize_u32 => Shape::Integer { unsigned: true },
        deserialize_u64 => Shape::Integer { unsigned: true },
        deserialize_u128 => Shape::Integer { unsigned: true },
        deserialize_f32 => Shape::Number,
        deserialize_f64 => Shape::Number,
        deserialize_char => Shape::String,
        deserialize_str => Shape::String,
        deserialize_string => Shape::String,
        deserialize_identifier => Shape::String,
        deserialize_unit => Shape::Null,
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: V,
    ) -> Result<V::Value, Traced> {
        self.leaf(Shape::Null)
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Traced> {
        // `null` is what an absent optional field means; the value's own shape is what a
        // file writes.
        visitor.visit_some(self)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        visitor: V,
    ) -> Result<V::Value, Traced> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Traced> {
        match self.path.split_first() {
            None => self.leaf(Shape::Seq),
            Some((Step::Element, rest)) => visitor.visit_seq(OneElement {
                next: Some(Tracer {
                    path: rest,
                    seen: self.seen,
                }),
            }),
            Some(_) => Err(Traced),
        }
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, _: V) -> Result<V::Value, Traced> {
        self.leaf(Shape::Tuple(len))
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        len: usize,
        _: V,
    ) -> Result<V::Value, Traced> {
        self.leaf(Shape::Tuple(len))
    }

    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Traced> {
        match self.path.split_first() {
            None => self.leaf(Shape::Map),
            Some((Step::Value, rest)) => visitor.visit_map(OneEntry {
                key: "key",
                value: Some(Tracer {
                    path: rest,
                    seen: self.seen,
                }),
            }),
            Some(_) => Err(Traced),
        }
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Traced> {
        match self.path.split_first() {
            None => self.leaf(Shape::Struct(fields)),
            Some((Step::Field(f), rest)) => visitor.visit_map(OneEntry {
                key: f,
                value: Some(Tracer {
                    path: rest,
                    seen: self.seen,
                }),
            }),
            Some(_) => Err(Traced),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        variants: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Traced> {
        self.leaf(Shape::Enum(variants))
    }
}

/// A list of one element, read by the tracer for the rest of the path.
struct OneElement<'p, 's> {
    next: Option<Tracer<'p, 's>>,
}

impl<'de> SeqAccess<'de> for OneElement<'_, '_> {
    type Error = Traced;
    fn next_element_seed<S: DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> Result<Option<S::Value>, Traced> {
        match self.next.take() {
            Some(t) => seed.deserialize(t).map(Some),
            None => Ok(None),
        }
    }
}

/// A map of one entry: `key`, then a value read by the tracer for the rest of the path.
struct OneEntry<'p, 's> {
    key: &'static str,
    value: Option<Tracer<'p, 's>>,
}

impl<'de> MapAccess<'de> for OneEntry<'_, '_> {
    type Error = Traced;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, Traced> {
        if self.value.is_none() {
            return Ok(None);
        }
        seed.deserialize(de::value::BorrowedStrDeserializer::new(self.key))
            .map(Some)
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Traced> {
        match self.value.take() {
            Some(t) => seed.deserialize(t),
            None => Err(Traced),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;
    use std::collections::BTreeMap;

    #[allow(dead_code)]
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        ess: f64,
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    #[serde(rename_all = "snake_case")]
    enum Select {
        Map,
        MostFrequent,
    }

    #[allow(dead_code)]
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Params {
        trials: u32,
        #[serde(default)]
        label: Option<String>,
        k: BTreeMap<String, usize>,
        prior: Inner,
        arcs: Vec<(String, String)>,
        select: Select,
        anything: serde_json::Value,
    }

    fn sub(plain: Value) -> Value {
        json!({"anyOf": [plain, {"$ref": SUBSTITUTION}]})
    }

    #[test]
    fn every_field_gets_the_shape_its_type_asks_for() {
        let s = params_schema::<Params>();
        let props = &s["anyOf"][0]["properties"];
        assert_eq!(s["anyOf"][0]["additionalProperties"], json!(false));
        assert_eq!(
            props["trials"],
            sub(json!({"type": "integer", "minimum": 0}))
        );
        assert_eq!(props["label"], json!({"type": "string"}));
        assert_eq!(
            props["k"],
            sub(json!({"type": "object", "additionalProperties":
                sub(json!({"type": "integer", "minimum": 0}))}))
        );
        assert_eq!(
            props["prior"]["anyOf"][0]["properties"]["ess"],
            sub(json!({"type": "number"}))
        );
        assert_eq!(
            props["arcs"],
            sub(json!({"type": "array", "items":
                sub(json!({"type": "array", "minItems": 2, "maxItems": 2}))}))
        );
        assert_eq!(
            props["select"]["anyOf"][0]["anyOf"][0],
            json!({"enum": ["map", "most_frequent"]})
        );
        assert_eq!(props["anything"], json!({}));
        let names: Vec<&String> = props.as_object().unwrap().keys().collect();
        assert_eq!(names.len(), 7, "{names:?}");
    }
}

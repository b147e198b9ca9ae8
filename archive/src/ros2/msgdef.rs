//! ROS 2 message definitions (`ros2msg`, the `.msg` syntax) as MCAP stores them: the schema
//! text of a channel holds the message's own definition, then each definition it depends on
//! after a line of `=` signs and a `MSG: pkg/Name` line (how rosbag2 and the reference
//! writers store them). Parsing gives [`MsgDefs`], every type resolved: a field's type is a
//! primitive, a (bounded) string, or a message defined in the text or among the common
//! `builtin_interfaces`, `std_msgs` and `geometry_msgs` types ([`super::common_types`]).
//!
//! Constants (`int32 LIMIT=7`) are not serialized and are skipped; default values
//! (`uint8 level 1`) do not change the encoding and are ignored.

use std::collections::BTreeMap;

use super::common_types::COMMON_TYPES;

/// A primitive field type of the `.msg` syntax.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    Bool,
    Byte,
    Char,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
}

impl Primitive {
    fn from_name(name: &str) -> Option<Primitive> {
        Some(match name {
            "bool" => Primitive::Bool,
            "byte" => Primitive::Byte,
            "char" => Primitive::Char,
            "int8" => Primitive::Int8,
            "uint8" => Primitive::UInt8,
            "int16" => Primitive::Int16,
            "uint16" => Primitive::UInt16,
            "int32" => Primitive::Int32,
            "uint32" => Primitive::UInt32,
            "int64" => Primitive::Int64,
            "uint64" => Primitive::UInt64,
            "float32" => Primitive::Float32,
            "float64" => Primitive::Float64,
            _ => return None,
        })
    }

    /// Size in bytes, which is also its CDR alignment.
    pub fn size(self) -> usize {
        match self {
            Primitive::Bool
            | Primitive::Byte
            | Primitive::Char
            | Primitive::Int8
            | Primitive::UInt8 => 1,
            Primitive::Int16 | Primitive::UInt16 => 2,
            Primitive::Int32 | Primitive::UInt32 | Primitive::Float32 => 4,
            Primitive::Int64 | Primitive::UInt64 | Primitive::Float64 => 8,
        }
    }

    /// The name as the `.msg` syntax spells it.
    pub fn name(self) -> &'static str {
        match self {
            Primitive::Bool => "bool",
            Primitive::Byte => "byte",
            Primitive::Char => "char",
            Primitive::Int8 => "int8",
            Primitive::UInt8 => "uint8",
            Primitive::Int16 => "int16",
            Primitive::UInt16 => "uint16",
            Primitive::Int32 => "int32",
            Primitive::UInt32 => "uint32",
            Primitive::Int64 => "int64",
            Primitive::UInt64 => "uint64",
            Primitive::Float32 => "float32",
            Primitive::Float64 => "float64",
        }
    }
}

/// What one element of a field is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    Primitive(Primitive),
    /// `string` or `string<=N`.
    String {
        bound: Option<u32>,
    },
    /// `wstring`: parsed, but neither decoded nor encoded (the reference decoder does not
    /// either).
    WString,
    /// A message type, by its resolved name `pkg/Name`.
    Message(String),
}

/// Whether a field is one element or an array of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayKind {
    Single,
    /// `T[N]`: exactly N elements, no length on the wire.
    Fixed(u32),
    /// `T[<=N]`: a sequence of at most N elements.
    Bounded(u32),
    /// `T[]`: a sequence.
    Unbounded,
}

/// One field of a message type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub base: BaseType,
    pub array: ArrayKind,
}

impl Field {
    /// The field's type as the `.msg` syntax writes it (`float64[3]`, `geometry_msgs/Twist`).
    pub fn type_text(&self) -> String {
        let base = match &self.base {
            BaseType::Primitive(p) => p.name().to_string(),
            BaseType::String { bound: None } => "string".into(),
            BaseType::String { bound: Some(n) } => format!("string<={n}"),
            BaseType::WString => "wstring".into(),
            BaseType::Message(m) => m.clone(),
        };
        match self.array {
            ArrayKind::Single => base,
            ArrayKind::Fixed(n) => format!("{base}[{n}]"),
            ArrayKind::Bounded(n) => format!("{base}[<={n}]"),
            ArrayKind::Unbounded => format!("{base}[]"),
        }
    }
}

/// One message type: its fields in definition (and wire) order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgType {
    /// `pkg/Name`.
    pub name: String,
    pub fields: Vec<Field>,
}

/// A schema's message types, every field's type resolved, and which one the schema names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MsgDefs {
    /// The schema's own type, `pkg/Name`.
    pub root: String,
    pub types: BTreeMap<String, MsgType>,
}

/// A definition that cannot be used: its schema, the section's type, the line (counted from 1
/// in the schema text, 0 when the whole definition is at fault) and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("ros2msg schema '{schema}': {}{reason}", if *.line > 0 { format!("line {} ({}): ", .line, .section) } else { String::new() })]
pub struct MsgDefError {
    pub schema: String,
    pub section: String,
    pub line: usize,
    pub reason: String,
}

/// `pkg/msg/Name`, `pkg/srv/Name` or `pkg/Name` as `pkg/Name`.
pub fn normalize_type_name(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, _, n] => format!("{pkg}/{n}"),
        _ => name.to_string(),
    }
}

impl MsgDefs {
    /// Parses the schema text of a channel whose schema is named `schema_name`, resolving
    /// every field's type against the text's own definitions and then the common types.
    pub fn parse(schema_name: &str, text: &str) -> Result<MsgDefs, MsgDefError> {
        let root = normalize_type_name(schema_name);
        let mut raw: BTreeMap<String, RawType> = BTreeMap::new();
        for section in sections(&root, text) {
            let name = section.name.clone();
            raw.entry(name)
                .or_insert(parse_section(schema_name, section)?);
        }
        for (name, common_text) in COMMON_TYPES {
            if !raw.contains_key(*name) {
                let section = Section {
                    name: (*name).to_string(),
                    lines: common_text.lines().map(|l| (0, l.to_string())).collect(),
                };
                raw.insert((*name).to_string(), parse_section(schema_name, section)?);
            }
        }
        let types = resolve(schema_name, &root, &raw)?;
        Ok(MsgDefs { root, types })
    }

    /// The schema's own type.
    pub fn root_type(&self) -> &MsgType {
        // parse() resolved the root, so it is present.
        &self.types[&self.root]
    }
}

/// One section of the schema text: the type it defines and its lines (with line numbers).
struct Section {
    name: String,
    lines: Vec<(usize, String)>,
}

/// A field whose message type is not resolved yet.
struct RawField {
    line: usize,
    name: String,
    /// The type as written, without array suffix.
    base: String,
    array: ArrayKind,
}

struct RawType {
    fields: Vec<RawField>,
}

/// Splits the text at separator lines (three or more `=` and nothing else); a section after
/// the first starts with `MSG: pkg/Name`.
fn sections(root: &str, text: &str) -> Vec<Section> {
    let mut out = vec![Section {
        name: root.to_string(),
        lines: Vec::new(),
    }];
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim();
        if trimmed.len() >= 3 && trimmed.chars().all(|c| c == '=') {
            out.push(Section {
                name: String::new(),
                lines: Vec::new(),
            });
            continue;
        }
        let current = out.last_mut().expect("out starts with one section");
        if let Some(name) = trimmed.strip_prefix("MSG:")
            && current.name.is_empty()
        {
            current.name = normalize_type_name(name.trim());
            continue;
        }
        current.lines.push((i + 1, line.to_string()));
    }
    out.retain(|s| !s.name.is_empty() || s.lines.iter().any(|(_, l)| !l.trim().is_empty()));
    out
}

/// The line without its comment (`#` outside quotes).
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    for (i, c) in line.char_indices() {
        match (c, quote) {
            ('"' | '\'', None) => quote = Some(c),
            (q, Some(open)) if q == open => quote = None,
            ('#', None) => return &line[..i],
            _ => {}
        }
    }
    line
}

fn parse_section(schema: &str, section: Section) -> Result<RawType, MsgDefError> {
    let err = |line: usize, reason: String| MsgDefError {
        schema: schema.to_string(),
        section: section.name.clone(),
        line,
        reason,
    };
    if section.name.is_empty() {
        return Err(err(
            section.lines.first().map_or(0, |l| l.0),
            "a definition after a separator line has no 'MSG: pkg/Name' line".into(),
        ));
    }
    let mut fields: Vec<RawField> = Vec::new();
    for (n, line) in &section.lines {
        let text = strip_comment(line).trim();
        if text.is_empty() {
            continue;
        }
        let (ty, rest) = text
            .split_once(char::is_whitespace)
            .ok_or_else(|| err(*n, format!("'{text}' is a type without a field name")))?;
        let rest = rest.trim_start();
        let name_end = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        let (name, after) = rest.split_at(name_end);
        if name.is_empty() {
            return Err(err(*n, format!("no field name after the type '{ty}'")));
        }
        if after.trim_start().starts_with('=') {
            continue; // a constant: not part of the message on the wire
        }
        let (base, array) = split_array(ty).map_err(|r| err(*n, r))?;
        if fields.iter().any(|f| f.name == name) {
            return Err(err(*n, format!("a second field named '{name}'")));
        }
        fields.push(RawField {
            line: *n,
            name: name.to_string(),
            base: base.to_string(),
            array,
        });
    }
    Ok(RawType { fields })
}

/// `float64[3]` → (`float64`, Fixed(3)); `int16[]`, `uint8[<=4]`; anything else is Single.
fn split_array(ty: &str) -> Result<(&str, ArrayKind), String> {
    let Some(open) = ty.find('[') else {
        return Ok((ty, ArrayKind::Single));
    };
    let inner = ty[open + 1..]
        .strip_suffix(']')
        .ok_or_else(|| format!("'{ty}': an array type ends with ']'"))?;
    let number = |s: &str| {
        s.parse::<u32>()
            .map_err(|_| format!("'{ty}': '{s}' is not an array size"))
    };
    let array = if inner.is_empty() {
        ArrayKind::Unbounded
    } else if let Some(bound) = inner.strip_prefix("<=") {
        ArrayKind::Bounded(number(bound)?)
    } else {
        ArrayKind::Fixed(number(inner)?)
    };
    Ok((&ty[..open], array))
}

/// Resolves every field's type, starting from the root and following message fields; a
/// type that is defined nowhere, or that contains itself, is an error naming the field.
fn resolve(
    schema: &str,
    root: &str,
    raw: &BTreeMap<String, RawType>,
) -> Result<BTreeMap<String, MsgType>, MsgDefError> {
    let mut types = BTreeMap::new();
    let mut stack: Vec<String> = Vec::new();
    resolve_one(schema, root, raw, &mut types, &mut stack, None)?;
    Ok(types)
}

fn resolve_one(
    schema: &str,
    name: &str,
    raw: &BTreeMap<String, RawType>,
    types: &mut BTreeMap<String, MsgType>,
    stack: &mut Vec<String>,
    used_by: Option<(&str, &RawField)>,
) -> Result<(), MsgDefError> {
    if types.contains_key(name) {
        return Ok(());
    }
    let err = |section: &str, line: usize, reason: String| MsgDefError {
        schema: schema.to_string(),
        section: section.to_string(),
        line,
        reason,
    };
    let Some(def) = raw.get(name) else {
        return Err(match used_by {
            Some((owner, f)) => err(
                owner,
                f.line,
                format!(
                    "field '{}' has type '{}', which the schema text does not define and \
                     which is not a common builtin_interfaces, std_msgs or geometry_msgs type",
                    f.name, f.base
                ),
            ),
            None => err(name, 0, format!("the schema text does not define '{name}'")),
        });
    };
    if stack.iter().any(|s| s == name) {
        let (owner, f) = used_by.expect("only a field can lead back to a type on the stack");
        return Err(err(
            owner,
            f.line,
            format!("field '{}' makes '{name}' contain itself", f.name),
        ));
    }
    stack.push(name.to_string());
    let package = name.split('/').next().unwrap_or("");
    let mut fields = Vec::new();
    for f in &def.fields {
        let base = base_type(package, &f.base).map_err(|r| err(name, f.line, r))?;
        if let BaseType::Message(m) = &base {
            resolve_one(schema, m, raw, types, stack, Some((name, f)))?;
        }
        fields.push(Field {
            name: f.name.clone(),
            base,
            array: f.array,
        });
    }
    stack.pop();
    types.insert(
        name.to_string(),
        MsgType {
            name: name.to_string(),
            fields,
        },
    );
    Ok(())
}

/// A type name as written in package `package`: a primitive, a string, or a message
/// (`Name` means `package/Name`; ROS 1's `Header`, `time` and `duration` are accepted).
fn base_type(package: &str, ty: &str) -> Result<BaseType, String> {
    if let Some(p) = Primitive::from_name(ty) {
        return Ok(BaseType::Primitive(p));
    }
    if ty == "string" {
        return Ok(BaseType::String { bound: None });
    }
    if let Some(bound) = ty.strip_prefix("string<=") {
        let n = bound
            .parse()
            .map_err(|_| format!("'{ty}': '{bound}' is not a string bound"))?;
        return Ok(BaseType::String { bound: Some(n) });
    }
    if ty == "wstring" || ty.starts_with("wstring<=") {
        return Ok(BaseType::WString);
    }
    let name = match ty {
        "Header" => "std_msgs/Header".to_string(),
        "time" => "builtin_interfaces/Time".to_string(),
        "duration" => "builtin_interfaces/Duration".to_string(),
        t if t.contains('/') => normalize_type_name(t),
        t => format!("{package}/{t}"),
    };
    let valid = name.split('/').count() == 2
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/');
    if !valid {
        return Err(format!("'{ty}' is not a type name"));
    }
    Ok(BaseType::Message(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dependencies_constants_defaults_and_common_types_resolve() {
        let text = "# comment\nint32 LIMIT=7\nstd_msgs/Header header\nPair[<=3] pairs # note\n\
                    uint8 level 1\nstring<=8 tag\nfloat64[3] xyz\n\
                    ================\nMSG: my_pkg/Pair\nstring key \"a#b\"\nfloat64 value\n";
        let d = MsgDefs::parse("my_pkg/msg/Thing", text).unwrap();
        let root = d.root_type();
        let fields: Vec<String> = root
            .fields
            .iter()
            .map(|f| format!("{} {}", f.type_text(), f.name))
            .collect();
        assert_eq!(
            fields,
            [
                "std_msgs/Header header",
                "my_pkg/Pair[<=3] pairs",
                "uint8 level",
                "string<=8 tag",
                "float64[3] xyz"
            ]
        );
        // std_msgs/Header came from the common types, and brought builtin_interfaces/Time.
        assert!(d.types.contains_key("builtin_interfaces/Time"));
        assert_eq!(d.types["my_pkg/Pair"].fields.len(), 2);
    }

    #[test]
    fn an_undefined_type_names_its_field_and_line() {
        let e = MsgDefs::parse("p/msg/A", "int32 a\nB b\n").unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.to_string().contains("field 'b' has type 'B'"), "{e}");
        let e = MsgDefs::parse("p/msg/A", "A inner\n").unwrap_err();
        assert!(e.to_string().contains("contain itself"), "{e}");
        let e = MsgDefs::parse("p/msg/A", "int32[x] a\n").unwrap_err();
        assert!(e.to_string().contains("not an array size"), "{e}");
    }
}

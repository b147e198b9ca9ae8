//! CDR (OMG Common Data Representation, the XCDR1 "plain" encoding ROS 2 messages use on the
//! wire and in bags), driven by parsed `ros2msg` definitions: [`decode`] turns a message's
//! bytes into a [`Value`], [`encode`] a [`Value`] into bytes.
//!
//! The layout: a 4-byte encapsulation header (`00 01` little-endian, `00 00` big-endian, two
//! option bytes), then the fields in definition order, each primitive aligned to its size
//! (8 at most) counted from the end of the header; strings as a u32 length that counts a
//! trailing NUL, the bytes and the NUL; sequences as a u32 element count and the elements;
//! fixed arrays as their elements; nested messages inline; a message without fields as one
//! byte (ROS 2 adds a `uint8` member so that the IDL struct is not empty).
//!
//! Decoding is strict, because a wrong schema or a damaged buffer must not give numbers that
//! look right: every length is checked against the bytes that remain before anything is
//! allocated, booleans are 0 or 1, strings end with their one NUL and are UTF-8, bounded strings
//! and sequences stay within their bound, and at most 3 bytes (padding) may follow the
//! message. Each error names the field path and the byte offset.

use super::msgdef::{ArrayKind, BaseType, Field, MsgDefs, MsgType, Primitive};
use super::value::Value;

/// A message that does not decode or encode: the field path (`twist.linear.x`, `names.2`),
/// the byte offset in the CDR buffer, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{} at byte {offset} of the CDR buffer: {reason}", if path.is_empty() { "the message".to_string() } else { format!("field '{path}'") })]
pub struct CdrError {
    pub path: String,
    pub offset: usize,
    pub reason: String,
}

/// Bytes of the encapsulation header in front of every CDR message.
const HEADER: usize = 4;

/// Decodes one message of the schema's root type.
pub fn decode(defs: &MsgDefs, data: &[u8]) -> Result<Value, CdrError> {
    let err = |offset, reason: String| CdrError {
        path: String::new(),
        offset,
        reason,
    };
    if data.len() < HEADER {
        return Err(err(
            0,
            format!(
                "{} bytes, but a CDR message starts with a 4-byte header (truncated buffer)",
                data.len()
            ),
        ));
    }
    let little_endian = match (data[0], data[1]) {
        (0, 0) => false,
        (0, 1) => true,
        (a, b) => {
            return Err(err(
                0,
                format!(
                    "encapsulation {a:02X} {b:02X} is not plain CDR (00 00 or 00 01); XCDR2 and \
                     parameter lists are not read here"
                ),
            ));
        }
    };
    let mut r = Reader {
        data,
        pos: HEADER,
        little_endian,
        path: Vec::new(),
    };
    let value = r.message(defs, defs.root_type())?;
    let rest = data.len() - r.pos;
    if rest > 3 {
        return Err(err(
            r.pos,
            format!(
                "{rest} bytes follow the message (at most 3 bytes of padding may): the buffer \
                 is longer than the schema says (wrong length or wrong schema)"
            ),
        ));
    }
    Ok(value)
}

struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    little_endian: bool,
    /// Field names and element indexes from the root to where the reader is.
    path: Vec<String>,
}

impl Reader<'_> {
    fn err(&self, reason: impl Into<String>) -> CdrError {
        CdrError {
            path: self.path.join("."),
            offset: self.pos,
            reason: reason.into(),
        }
    }

    fn align(&mut self, size: usize) -> Result<(), CdrError> {
        let misalignment = (self.pos - HEADER) % size;
        if misalignment > 0 {
            self.take(size - misalignment)?;
        }
        Ok(())
    }

    fn take(&mut self, n: usize) -> Result<&[u8], CdrError> {
        let remaining = self.data.len() - self.pos;
        if n > remaining {
            return Err(self.err(format!(
                "needs {n} bytes but only {remaining} remain (truncated buffer, wrong length \
                 or wrong schema)"
            )));
        }
        let start = self.pos;
        self.pos += n;
        Ok(&self.data[start..self.pos])
    }

    /// `N` bytes of one primitive, aligned, in the buffer's byte order made little-endian.
    fn raw<const N: usize>(&mut self) -> Result<[u8; N], CdrError> {
        self.align(N)?;
        let little = self.little_endian;
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        if !little {
            a.reverse();
        }
        Ok(a)
    }

    fn u32(&mut self) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.raw::<4>()?))
    }

    fn primitive(&mut self, p: Primitive) -> Result<Value, CdrError> {
        Ok(match p {
            Primitive::Bool => match self.raw::<1>()?[0] {
                0 => Value::Bool(false),
                1 => Value::Bool(true),
                b => {
                    self.pos -= 1;
                    return Err(self.err(format!("a bool is 0 or 1, not {b}")));
                }
            },
            Primitive::Byte | Primitive::UInt8 => Value::UInt(u64::from(self.raw::<1>()?[0])),
            Primitive::Char | Primitive::Int8 => Value::Int(i64::from(self.raw::<1>()?[0] as i8)),
            Primitive::Int16 => Value::Int(i64::from(i16::from_le_bytes(self.raw()?))),
            Primitive::UInt16 => Value::UInt(u64::from(u16::from_le_bytes(self.raw()?))),
            Primitive::Int32 => Value::Int(i64::from(i32::from_le_bytes(self.raw()?))),
            Primitive::UInt32 => Value::UInt(u64::from(u32::from_le_bytes(self.raw()?))),
            Primitive::Int64 => Value::Int(i64::from_le_bytes(self.raw()?)),
            Primitive::UInt64 => Value::UInt(u64::from_le_bytes(self.raw()?)),
            Primitive::Float32 => Value::Float(f64::from(f32::from_le_bytes(self.raw()?))),
            Primitive::Float64 => Value::Float(f64::from_le_bytes(self.raw()?)),
        })
    }

    fn string(&mut self, bound: Option<u32>) -> Result<Value, CdrError> {
        let len = self.u32()? as usize;
        if len == 0 {
            // Some serializers write the empty string without its NUL.
            return Ok(Value::String(String::new()));
        }
        let at = self.pos;
        let bytes = self.take(len)?;
        let (text, nul) = bytes.split_at(len - 1);
        if nul != [0] || text.contains(&0) {
            let e = self.err("a string does not end with its one NUL byte (wrong length?)");
            return Err(CdrError { offset: at, ..e });
        }
        let text = match std::str::from_utf8(text) {
            Ok(t) => t.to_string(),
            Err(e) => {
                let e = self.err(format!("a string is not UTF-8 ({e})"));
                return Err(CdrError { offset: at, ..e });
            }
        };
        if let Some(b) = bound
            && text.len() > b as usize
        {
            return Err(self.err(format!(
                "a string of {} bytes, over its bound of {b}",
                text.len()
            )));
        }
        Ok(Value::String(text))
    }

    fn element(&mut self, defs: &MsgDefs, base: &BaseType) -> Result<Value, CdrError> {
        match base {
            BaseType::Primitive(p) => self.primitive(*p),
            BaseType::String { bound } => self.string(*bound),
            BaseType::WString => {
                Err(self
                    .err("wstring is not decoded here (nor by the reference decoder); use string"))
            }
            BaseType::Message(name) => self.message(defs, &defs.types[name]),
        }
    }

    /// The fewest bytes one element can take (alignment aside, and at least 1, so that a
    /// count of elements that take no bytes cannot make the reader loop for nothing), so that
    /// a sequence count can be checked against what remains before anything is allocated.
    fn min_size(defs: &MsgDefs, base: &BaseType) -> usize {
        match base {
            BaseType::Primitive(p) => p.size(),
            BaseType::String { .. } | BaseType::WString => 4,
            BaseType::Message(name) => defs.types[name]
                .fields
                .iter()
                .map(|f| match f.array {
                    ArrayKind::Single => Self::min_size(defs, &f.base),
                    ArrayKind::Fixed(n) => {
                        (n as usize).saturating_mul(Self::min_size(defs, &f.base))
                    }
                    ArrayKind::Bounded(_) | ArrayKind::Unbounded => 4,
                })
                .fold(0usize, usize::saturating_add)
                .max(1),
        }
    }

    fn field(&mut self, defs: &MsgDefs, f: &Field) -> Result<Value, CdrError> {
        let count = match f.array {
            ArrayKind::Single => return self.element(defs, &f.base),
            ArrayKind::Fixed(n) => n as usize,
            ArrayKind::Bounded(_) | ArrayKind::Unbounded => self.u32()? as usize,
        };
        if let ArrayKind::Bounded(b) = f.array
            && count > b as usize
        {
            return Err(self.err(format!(
                "a sequence of {count} elements, over its bound of {b}"
            )));
        }
        let remaining = self.data.len() - self.pos;
        if count.saturating_mul(Self::min_size(defs, &f.base)) > remaining {
            return Err(self.err(format!(
                "{count} elements cannot fit in the {remaining} bytes that remain (truncated \
                 buffer, wrong length or wrong schema)"
            )));
        }
        let mut items = Vec::with_capacity(count);
        for i in 0..count {
            self.path.push(i.to_string());
            items.push(self.element(defs, &f.base)?);
            self.path.pop();
        }
        Ok(Value::Array(items))
    }

    fn message(&mut self, defs: &MsgDefs, t: &MsgType) -> Result<Value, CdrError> {
        if t.fields.is_empty() {
            self.take(1)?;
            return Ok(Value::Message(Vec::new()));
        }
        let mut fields = Vec::with_capacity(t.fields.len());
        for f in &t.fields {
            self.path.push(f.name.clone());
            let v = self.field(defs, f)?;
            self.path.pop();
            fields.push((f.name.clone(), v));
        }
        Ok(Value::Message(fields))
    }
}

/// Encodes `value` as a message of the schema's root type, little-endian. The value must
/// have every field of the type, in any order, each of the field's type (integers must fit).
pub fn encode(defs: &MsgDefs, value: &Value) -> Result<Vec<u8>, CdrError> {
    let mut w = Writer {
        out: vec![0, 1, 0, 0],
        path: Vec::new(),
    };
    w.message(defs, defs.root_type(), value)?;
    Ok(w.out)
}

struct Writer {
    out: Vec<u8>,
    path: Vec<String>,
}

impl Writer {
    fn err(&self, reason: impl Into<String>) -> CdrError {
        CdrError {
            path: self.path.join("."),
            offset: self.out.len(),
            reason: reason.into(),
        }
    }

    fn put(&mut self, bytes: &[u8]) {
        let misalignment = (self.out.len() - HEADER) % bytes.len();
        if misalignment > 0 {
            self.out
                .resize(self.out.len() + bytes.len() - misalignment, 0);
        }
        self.out.extend_from_slice(bytes);
    }

    fn length(&mut self, n: usize) -> Result<(), CdrError> {
        let n = u32::try_from(n).map_err(|_| self.err(format!("{n} is over CDR's u32 lengths")))?;
        self.put(&n.to_le_bytes());
        Ok(())
    }

    fn mismatch(&self, expected: &str, v: &Value) -> CdrError {
        self.err(format!("expected {expected}, found {}", v.kind()))
    }

    fn int(&self, v: &Value, min: i128, max: i128, name: &str) -> Result<i128, CdrError> {
        let i = match v {
            Value::Int(i) => i128::from(*i),
            Value::UInt(u) => i128::from(*u),
            other => return Err(self.mismatch(&format!("an integer ({name})"), other)),
        };
        if i < min || i > max {
            return Err(self.err(format!("{i} does not fit in {name}")));
        }
        Ok(i)
    }

    fn primitive(&mut self, p: Primitive, v: &Value) -> Result<(), CdrError> {
        let name = p.name();
        match p {
            Primitive::Bool => match v {
                Value::Bool(b) => self.put(&[u8::from(*b)]),
                other => return Err(self.mismatch("a bool", other)),
            },
            Primitive::Float32 | Primitive::Float64 => {
                let f = v.as_f64().ok_or_else(|| self.mismatch("a number", v))?;
                if p == Primitive::Float32 {
                    self.put(&(f as f32).to_le_bytes());
                } else {
                    self.put(&f.to_le_bytes());
                }
            }
            Primitive::Byte | Primitive::UInt8 => {
                self.put(&[self.int(v, 0, 255, name)? as u8]);
            }
            Primitive::Char | Primitive::Int8 => {
                self.put(&(self.int(v, -128, 127, name)? as i8).to_le_bytes());
            }
            Primitive::Int16 => {
                let i = self.int(v, i16::MIN.into(), i16::MAX.into(), name)?;
                self.put(&(i as i16).to_le_bytes());
            }
            Primitive::UInt16 => {
                self.put(&(self.int(v, 0, u16::MAX.into(), name)? as u16).to_le_bytes())
            }
            Primitive::Int32 => {
                let i = self.int(v, i32::MIN.into(), i32::MAX.into(), name)?;
                self.put(&(i as i32).to_le_bytes());
            }
            Primitive::UInt32 => {
                self.put(&(self.int(v, 0, u32::MAX.into(), name)? as u32).to_le_bytes())
            }
            Primitive::Int64 => {
                let i = self.int(v, i64::MIN.into(), i64::MAX.into(), name)?;
                self.put(&(i as i64).to_le_bytes());
            }
            Primitive::UInt64 => {
                self.put(&(self.int(v, 0, u64::MAX.into(), name)? as u64).to_le_bytes())
            }
        }
        Ok(())
    }

    fn element(&mut self, defs: &MsgDefs, base: &BaseType, v: &Value) -> Result<(), CdrError> {
        match base {
            BaseType::Primitive(p) => self.primitive(*p, v),
            BaseType::String { bound } => {
                let Value::String(s) = v else {
                    return Err(self.mismatch("a string", v));
                };
                if let Some(b) = bound
                    && s.len() > *b as usize
                {
                    return Err(self.err(format!("{} bytes, over the bound of {b}", s.len())));
                }
                self.length(s.len() + 1)?;
                self.out.extend_from_slice(s.as_bytes());
                self.out.push(0);
                Ok(())
            }
            BaseType::WString => Err(self.err("wstring is not encoded here; use string")),
            BaseType::Message(name) => self.message(defs, &defs.types[name], v),
        }
    }

    fn field(&mut self, defs: &MsgDefs, f: &Field, v: &Value) -> Result<(), CdrError> {
        if f.array == ArrayKind::Single {
            return self.element(defs, &f.base, v);
        }
        let Value::Array(items) = v else {
            return Err(self.mismatch(&format!("an array ({})", f.type_text()), v));
        };
        match f.array {
            ArrayKind::Fixed(n) if items.len() != n as usize => {
                return Err(self.err(format!("{} elements for {}", items.len(), f.type_text())));
            }
            ArrayKind::Bounded(b) if items.len() > b as usize => {
                return Err(self.err(format!("{} elements for {}", items.len(), f.type_text())));
            }
            ArrayKind::Fixed(_) | ArrayKind::Single => {}
            ArrayKind::Bounded(_) | ArrayKind::Unbounded => self.length(items.len())?,
        }
        for (i, item) in items.iter().enumerate() {
            self.path.push(i.to_string());
            self.element(defs, &f.base, item)?;
            self.path.pop();
        }
        Ok(())
    }

    fn message(&mut self, defs: &MsgDefs, t: &MsgType, v: &Value) -> Result<(), CdrError> {
        if !matches!(v, Value::Message(_)) {
            return Err(self.mismatch(&format!("a message ({})", t.name), v));
        }
        if t.fields.is_empty() {
            self.out.push(0);
            return Ok(());
        }
        for f in &t.fields {
            self.path.push(f.name.clone());
            let fv = v
                .field(&f.name)
                .ok_or_else(|| self.err(format!("missing ({} {})", f.type_text(), f.name)))?;
            self.field(defs, f, fv)?;
            self.path.pop();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn defs(name: &str, text: &str) -> MsgDefs {
        MsgDefs::parse(name, text).unwrap()
    }

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        // uint8 then float64: 7 bytes of padding after the uint8, counted from byte 4.
        let d = defs("p/msg/A", "uint8 a\nfloat64 b\nstring s\nint16[] v");
        let v = Value::Message(vec![
            ("a".into(), Value::UInt(7)),
            ("b".into(), Value::Float(0.5)),
            ("s".into(), Value::String("hi".into())),
            ("v".into(), Value::Array(vec![Value::Int(-2)])),
        ]);
        let bytes = encode(&d, &v).unwrap();
        let mut expected = vec![0, 1, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0];
        expected.extend_from_slice(&0.5f64.to_le_bytes());
        expected.extend_from_slice(&[3, 0, 0, 0, b'h', b'i', 0, 0]); // string, pad to 4
        expected.extend_from_slice(&[1, 0, 0, 0, 0xFE, 0xFF]);
        assert_eq!(bytes, expected);
        assert_eq!(decode(&d, &bytes).unwrap(), v);
    }

    #[test]
    fn big_endian_buffers_decode() {
        let d = defs("p/msg/A", "int32 a\nfloat32 b");
        let mut bytes = vec![0, 0, 0, 0];
        bytes.extend_from_slice(&(-3i32).to_be_bytes());
        bytes.extend_from_slice(&1.5f32.to_be_bytes());
        let v = decode(&d, &bytes).unwrap();
        assert_eq!(v.at_path("a"), Some(&Value::Int(-3)));
        assert_eq!(v.at_path("b"), Some(&Value::Float(1.5)));
    }

    #[test]
    fn damage_is_named_by_field_and_offset() {
        let d = defs("p/msg/A", "int32 a\nstring[] names\nbool ok");
        let good = encode(
            &d,
            &Value::Message(vec![
                ("a".into(), Value::Int(1)),
                (
                    "names".into(),
                    Value::Array(vec![Value::String("x".into()), Value::String("yz".into())]),
                ),
                ("ok".into(), Value::Bool(true)),
            ]),
        )
        .unwrap();
        assert!(decode(&d, &good).is_ok());
        let e = decode(&d, &good[..good.len() - 1]).unwrap_err();
        assert_eq!(e.path, "ok");
        assert!(e.to_string().contains("truncated buffer"), "{e}");
        let mut long = good.clone();
        long[8] = 200; // the sequence count
        let e = decode(&d, &long).unwrap_err();
        assert_eq!(e.path, "names");
        assert!(e.to_string().contains("200 elements cannot fit"), "{e}");
        let mut bad_len = good.clone();
        bad_len[12] = 3; // "x" said to be 3 bytes with its NUL
        let e = decode(&d, &bad_len).unwrap_err();
        assert_eq!(e.path, "names.0");
        let mut padded = good.clone();
        padded.extend_from_slice(&[0; 4]);
        let e = decode(&d, &padded).unwrap_err();
        assert!(e.to_string().contains("4 bytes follow the message"), "{e}");
        let e = encode(&d, &Value::Message(vec![("a".into(), Value::Int(1))])).unwrap_err();
        assert_eq!(e.path, "names");
        let e = encode(
            &d,
            &Value::Message(vec![("a".into(), Value::String("1".into()))]),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("expected an integer (int32), found a string"),
            "{e}"
        );
    }

    #[test]
    fn a_message_without_fields_is_one_byte() {
        let d = defs("std_msgs/msg/Empty", "");
        let bytes = encode(&d, &Value::Message(vec![])).unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 0]);
        assert_eq!(decode(&d, &bytes).unwrap(), Value::Message(vec![]));
    }
}

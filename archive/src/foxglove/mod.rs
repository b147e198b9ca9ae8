//! Foxglove's well-known schemas, so that Foxglove's panels show the project's recordings and
//! run archives: `foxglove.SceneUpdate` and `foxglove.FrameTransform` for the 3D panel (the
//! task's slots as frames, the objects in them as cubes and spheres sized by class, the
//! action as text), `foxglove.Log` for the Log panel (a recording's steps, a run's events by
//! stage with a level by outcome) and `foxglove.CompressedImage` for the Image panel (an
//! episode strip). Messages are JSON (message encoding `json`) with Foxglove's published JSON
//! Schemas (schema encoding `jsonschema`) embedded byte for byte from the npm package
//! `@foxglove/schemas` (`schemas/README.md` says which version and under which licence).
//!
//! `wire.rs` holds the message structs in the schemas' field order; `scene.rs` draws one
//! step of a recording; this file holds the schemas, times and the log levels.

mod scene;
mod wire;

pub use scene::{ObjectShape, SceneLayout, SceneObject};
pub(crate) use scene::{slot_transforms, step_scene};
pub(crate) use wire::{CompressedImage, Log, Time};

/// `foxglove.SceneUpdate`, as `@foxglove/schemas` publishes it.
pub const SCENE_UPDATE_SCHEMA: &str = include_str!("schemas/foxglove.SceneUpdate.json");
/// `foxglove.FrameTransform`.
pub const FRAME_TRANSFORM_SCHEMA: &str = include_str!("schemas/foxglove.FrameTransform.json");
/// `foxglove.Log`.
pub const LOG_SCHEMA: &str = include_str!("schemas/foxglove.Log.json");
/// `foxglove.CompressedImage`.
pub const COMPRESSED_IMAGE_SCHEMA: &str = include_str!("schemas/foxglove.CompressedImage.json");

/// (schema name, schema text) of every embedded schema, for tests and tools.
pub const SCHEMAS: [(&str, &str); 4] = [
    ("foxglove.SceneUpdate", SCENE_UPDATE_SCHEMA),
    ("foxglove.FrameTransform", FRAME_TRANSFORM_SCHEMA),
    ("foxglove.Log", LOG_SCHEMA),
    ("foxglove.CompressedImage", COMPRESSED_IMAGE_SCHEMA),
];

/// The version of `@foxglove/schemas` the schemas were taken from.
pub const SCHEMAS_PACKAGE: &str = "@foxglove/schemas@2.1.0";

/// `foxglove.LogLevel`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
}

/// One second in the nanoseconds of MCAP log times.
pub const SECOND_NS: u64 = 1_000_000_000;

impl Time {
    /// A log time in nanoseconds as Foxglove's `time`.
    pub(crate) fn from_ns(ns: u64) -> Time {
        Time {
            sec: ns / SECOND_NS,
            nsec: (ns % SECOND_NS) as u32,
        }
    }
}

/// Standard base64 with padding (RFC 4648), for `CompressedImage.data`.
pub(crate) fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ALPHABET[((n >> shift) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }

    #[test]
    fn embedded_schemas_are_json_schemas_named_as_registered() {
        for (name, text) in SCHEMAS {
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(v["title"], name);
            assert_eq!(v["type"], "object");
        }
        assert_eq!(Time::from_ns(20 * SECOND_NS + 5), Time { sec: 20, nsec: 5 });
    }
}

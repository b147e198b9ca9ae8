//! The JSON messages of the Foxglove schemas this crate writes, each with every field its
//! schema requires, in the schema's order. Primitives the project does not draw (arrows,
//! cylinders, lines, triangles, models) are written as the empty arrays the schema requires.

use serde::Serialize;

/// `time` / `duration`: seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    /// At `(x, y, z)`, not rotated.
    pub fn at(x: f64, y: f64, z: f64) -> Pose {
        Pose {
            position: Vector3 { x, y, z },
            orientation: Quaternion::IDENTITY,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

/// `foxglove.CubePrimitive` and `foxglove.SpherePrimitive` (the same fields).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolidPrimitive {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

/// `foxglove.TextPrimitive`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TextPrimitive {
    pub pose: Pose,
    pub billboard: bool,
    pub font_size: f64,
    pub scale_invariant: bool,
    pub color: Color,
    pub text: String,
}

/// `foxglove.KeyValuePair`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

/// `foxglove.SceneEntity`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    /// Zero: shown until an entity with the same id replaces it.
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: [(); 0],
    pub cubes: Vec<SolidPrimitive>,
    pub spheres: Vec<SolidPrimitive>,
    pub cylinders: [(); 0],
    pub lines: [(); 0],
    pub triangles: [(); 0],
    pub texts: Vec<TextPrimitive>,
    pub models: [(); 0],
}

/// `foxglove.SceneUpdate` (it never deletes: every step replaces the entities by id).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneUpdate {
    pub deletions: [(); 0],
    pub entities: Vec<SceneEntity>,
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameTransform {
    pub timestamp: Time,
    pub parent_frame_id: String,
    pub child_frame_id: String,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `foxglove.Log`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Log {
    pub timestamp: Time,
    /// A `foxglove.LogLevel` value.
    pub level: u8,
    pub message: String,
    pub name: String,
    pub file: String,
    pub line: u32,
}

/// `foxglove.CompressedImage`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct CompressedImage {
    pub timestamp: Time,
    pub frame_id: String,
    /// base64 of the image file's bytes.
    pub data: String,
    /// `png`, `jpeg`, `webp` or `avif`.
    pub format: String,
}

//! A recording's step as a Foxglove 3D scene: the task's slots are frames in a row on the
//! `table` frame (`slot/<name>`, [`SLOT_SPACING`] apart), each holding its object as a cube
//! or a sphere of the object's class size and colour, labelled with the slot's and object's
//! names; the step's action is text above the row. What the objects look like is the
//! caller's ([`SceneLayout`], built from the task), so that this crate stays task-agnostic.

use std::collections::BTreeMap;

use super::wire::{
    Color, FrameTransform, Pose, Quaternion, SceneEntity, SceneUpdate, SolidPrimitive,
    TextPrimitive, Time, Vector3,
};

/// The fixed frame the slots stand on.
pub const TABLE_FRAME: &str = "table";
/// Distance between neighbouring slots, in metres.
pub const SLOT_SPACING: f64 = 0.4;

/// How an object is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectShape {
    Cube,
    Sphere,
}

/// One object as the 3D panel draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    pub name: String,
    pub shape: ObjectShape,
    /// Edge or diameter, in metres.
    pub size: f64,
    /// Red, green, blue, alpha in 0..=1.
    pub color: [f64; 4],
}

/// What the scene of each state shows: the slots in order, and per state name the object in
/// each slot (`None` for an empty slot; a state whose slots are all `None`, such as an invalid
/// state, shows the empty slots).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneLayout {
    pub slots: Vec<String>,
    pub states: BTreeMap<String, Vec<Option<SceneObject>>>,
}

const WHITE: Color = Color {
    r: 1.0,
    g: 1.0,
    b: 1.0,
    a: 1.0,
};

fn slot_frame(slot: &str) -> String {
    format!("slot/{slot}")
}

fn text(pose: Pose, font_size: f64, text: String) -> TextPrimitive {
    TextPrimitive {
        pose,
        billboard: true,
        font_size,
        scale_invariant: false,
        color: WHITE,
        text,
    }
}

fn entity(time: Time, frame_id: String, id: String) -> SceneEntity {
    SceneEntity {
        timestamp: time,
        frame_id,
        id,
        lifetime: Time { sec: 0, nsec: 0 },
        frame_locked: true,
        metadata: Vec::new(),
        arrows: [],
        cubes: Vec::new(),
        spheres: Vec::new(),
        cylinders: [],
        lines: [],
        triangles: [],
        texts: Vec::new(),
        models: [],
    }
}

/// The slots' frames on the table, at `time`.
pub(crate) fn slot_transforms(layout: &SceneLayout, time: Time) -> Vec<FrameTransform> {
    layout
        .slots
        .iter()
        .enumerate()
        .map(|(i, slot)| FrameTransform {
            timestamp: time,
            parent_frame_id: TABLE_FRAME.to_string(),
            child_frame_id: slot_frame(slot),
            translation: Vector3 {
                x: i as f64 * SLOT_SPACING,
                y: 0.0,
                z: 0.0,
            },
            rotation: Quaternion::IDENTITY,
        })
        .collect()
}

/// The scene of one step: every slot with its object, and `caption` (the action) above.
pub(crate) fn step_scene(
    layout: &SceneLayout,
    state: &str,
    caption: String,
    time: Time,
) -> Result<SceneUpdate, String> {
    let contents = layout
        .states
        .get(state)
        .ok_or_else(|| format!("state '{state}' is not one of the scene layout's states"))?;
    if contents.len() != layout.slots.len() {
        return Err(format!(
            "state '{state}' has {} slots in the scene layout, which has {} slots",
            contents.len(),
            layout.slots.len()
        ));
    }
    let mut entities = Vec::with_capacity(layout.slots.len() + 1);
    for (slot, object) in layout.slots.iter().zip(contents) {
        let mut e = entity(time, slot_frame(slot), slot_frame(slot));
        let mut label = slot.clone();
        if let Some(o) = object {
            let solid = SolidPrimitive {
                pose: Pose::at(0.0, 0.0, o.size / 2.0),
                size: Vector3 {
                    x: o.size,
                    y: o.size,
                    z: o.size,
                },
                color: Color {
                    r: o.color[0],
                    g: o.color[1],
                    b: o.color[2],
                    a: o.color[3],
                },
            };
            match o.shape {
                ObjectShape::Cube => e.cubes.push(solid),
                ObjectShape::Sphere => e.spheres.push(solid),
            }
            label = format!("{slot}: {}", o.name);
        }
        e.texts.push(text(Pose::at(0.0, -0.15, 0.0), 0.05, label));
        entities.push(e);
    }
    let middle = (layout.slots.len().max(1) - 1) as f64 * SLOT_SPACING / 2.0;
    let mut action = entity(time, TABLE_FRAME.to_string(), "action".to_string());
    action
        .texts
        .push(text(Pose::at(middle, 0.0, 0.4), 0.08, caption));
    entities.push(action);
    Ok(SceneUpdate {
        deletions: [],
        entities,
    })
}

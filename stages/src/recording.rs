//! The project's recordings (`record_demonstrations`' demonstrations, Fig. 7's rollouts) as
//! Foxglove shows them: `archive::write_recording` with the task's scene, so that the 3D
//! panel draws each step's slots and objects. The layout comes from the task declaration:
//! a slot per task slot, and per state the object in each slot drawn as a sphere (shape
//! `circle`) or a cube (any other shape) of its size class (small 6 cm, medium 10 cm, big
//! 14 cm), coloured by its place among the task's objects. One step lasts 1 s of the
//! timeline (the archive's default), so a 21-step demonstration spans 20 s.

use std::collections::BTreeMap;

use archive::foxglove::{ObjectShape, SceneLayout, SceneObject};
use archive::{Demonstrations, RecordingView};
use taskmodel::Task;

/// Colours of the task's objects in declaration order (the empty marker is never drawn).
const PALETTE: [[f64; 4]; 6] = [
    [0.90, 0.30, 0.25, 1.0],
    [0.25, 0.55, 0.90, 1.0],
    [0.95, 0.75, 0.20, 1.0],
    [0.35, 0.75, 0.40, 1.0],
    [0.65, 0.40, 0.80, 1.0],
    [0.55, 0.55, 0.55, 1.0],
];

fn feature<'t>(o: &'t taskmodel::TaskObject, name: &str) -> Option<&'t str> {
    o.features
        .iter()
        .find(|(v, _)| v == name)
        .map(|(_, s)| s.as_str())
}

/// What the 3D panel shows of each of the task's states.
pub fn scene_layout(task: &Task) -> SceneLayout {
    let objects: Vec<Option<SceneObject>> = task
        .objects()
        .iter()
        .enumerate()
        .map(|(i, o)| {
            (!o.is_empty).then(|| SceneObject {
                name: o.name.clone(),
                shape: match feature(o, "Shape") {
                    Some("circle") => ObjectShape::Sphere,
                    _ => ObjectShape::Cube,
                },
                size: match feature(o, "Size") {
                    Some("small") => 0.06,
                    Some("big") => 0.14,
                    _ => 0.10,
                },
                color: PALETTE[i % PALETTE.len()],
            })
        })
        .collect();
    let states: BTreeMap<String, Vec<Option<SceneObject>>> = (0..task.num_states())
        .map(|x| {
            let slots = task.state_slots(x).unwrap_or_default();
            let drawn = slots
                .iter()
                .map(|&o| objects.get(o).cloned().flatten())
                .collect();
            (task.state_name(x), drawn)
        })
        .collect();
    SceneLayout {
        slots: task.slots().to_vec(),
        states,
    }
}

/// The recording's MCAP bytes with the task's scene.
pub fn write_task_recording(
    task: &Task,
    d: &Demonstrations,
) -> Result<Vec<u8>, archive::ArchiveError> {
    let view = RecordingView {
        scene: Some(scene_layout(task)),
        ..RecordingView::default()
    };
    archive::write_recording(d, &view)
}

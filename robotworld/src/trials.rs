//! Trials: the robot's own interaction runs (and demonstrations seen from outside), drawn by
//! the world's design, and their continuous CSV form.
//!
//! CSV format (comma-separated, one header line, `\n` line ends):
//! `Action,Color,Shape,Size,ObjVel,ObjHandVel,HandVel,Contact`; the first four columns hold
//! the state names of the Baltazar data (`grasp`, `green2`, `circle`, `small`, ...), the last
//! four the continuous perceptions in m/s, m/s, m/s and s, written as shortest round-trip
//! decimals so that a write-read cycle is exact.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

use crate::dynamics::{Actor, Effects};
use crate::viewpoint::Viewpoint;
use crate::vocab::{Action, Colour, Perception, Shape, Size};
use crate::world::{Object, World, WorldError};

/// Number of trials of the real Baltazar data set, the default for [`simulate_trials`].
pub const DEFAULT_TRIALS: usize = 254;

/// One action on one object and its continuous effects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub action: Action,
    pub colour: Colour,
    pub shape: Shape,
    pub size: Size,
    pub effects: Effects,
}

/// The CSV header of continuous trials.
pub const CSV_HEADER: &str = "Action,Color,Shape,Size,ObjVel,ObjHandVel,HandVel,Contact";

/// Why a trial CSV could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrialsError {
    #[error("trial CSV: the header must be `{CSV_HEADER}`, found `{found}`")]
    Header { found: String },
    #[error("trial CSV, line {line}: expected 8 comma-separated fields, found {found}")]
    FieldCount { line: usize, found: usize },
    #[error("trial CSV, line {line}, column {column}: `{value}` is not valid; expected {expected}")]
    Value {
        line: usize,
        column: &'static str,
        value: String,
        expected: String,
    },
    #[error("trial CSV is empty; expected the header `{CSV_HEADER}`")]
    Empty,
    #[error("trial CSV, {0}")]
    Quoting(#[from] tabular::QuoteError),
}

/// Draws an index with probability proportional to `weights` (fixed summation order).
fn draw_weighted<R: Rng + ?Sized>(weights: &[f64], rng: &mut R) -> usize {
    let total: f64 = weights.iter().sum();
    let mut u = rng.random::<f64>() * total;
    let mut last_positive = 0;
    for (i, &w) in weights.iter().enumerate() {
        if w > 0.0 {
            last_positive = i;
            if u < w {
                return i;
            }
            u -= w;
        }
    }
    // Rounding can leave u marginally above the last weight.
    last_positive
}

/// Draws an object for `action` by the design's object weights and exclusions.
pub fn draw_object<'w, R: Rng + ?Sized>(
    world: &'w World,
    action: Action,
    rng: &mut R,
) -> &'w Object {
    let weights: Vec<f64> = world
        .objects
        .iter()
        .map(|o| {
            if world.design.exclude.iter().any(|e| e.forbids(action, o)) {
                0.0
            } else {
                o.weight
            }
        })
        .collect();
    &world.objects[draw_weighted(&weights, rng)]
}

/// Draws an action by the design's action weights.
pub fn draw_action<R: Rng + ?Sized>(world: &World, rng: &mut R) -> Action {
    let weights: Vec<f64> = Action::ALL
        .iter()
        .map(|&a| world.design.action_weights.get(a))
        .collect();
    Action::ALL[draw_weighted(&weights, rng)]
}

fn trial(action: Action, object: &Object, effects: Effects) -> Trial {
    Trial {
        action,
        colour: object.colour,
        shape: object.shape,
        size: object.size,
        effects,
    }
}

/// The robot's own interaction trials: `n` times, draw an action and an object by the design
/// and perform it (use [`DEFAULT_TRIALS`] or `world.design.trials` for `n`).
pub fn simulate_trials<R: Rng + ?Sized>(
    world: &World,
    n: usize,
    rng: &mut R,
) -> Result<Vec<Trial>, WorldError> {
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let action = draw_action(world, rng);
        let object = draw_object(world, action, rng);
        let effects = world.perform(&Actor::ROBOT, action, object, rng)?;
        out.push(trial(action, object, effects));
    }
    Ok(out)
}

/// Demonstrations seen from `viewpoint`: for each action with a positive design weight (in
/// the order grasp, tap, touch), `n_per_action` times draw an object by the design, let the
/// demonstrator act and record what the robot perceives.
pub fn simulate_demonstrations<R: Rng + ?Sized>(
    world: &World,
    viewpoint: &Viewpoint,
    n_per_action: usize,
    rng: &mut R,
) -> Result<Vec<Trial>, WorldError> {
    let mut out = Vec::new();
    for action in Action::ALL {
        if world.design.action_weights.get(action) <= 0.0 {
            continue;
        }
        for _ in 0..n_per_action {
            let object = draw_object(world, action, rng);
            let effects = viewpoint.demonstrate(world, action, object, rng)?;
            out.push(trial(action, object, effects));
        }
    }
    Ok(out)
}

/// Writes trials as CSV (see the module doc).
pub fn trials_to_csv(trials: &[Trial]) -> String {
    let mut s = String::with_capacity(64 * (trials.len() + 1));
    s.push_str(CSV_HEADER);
    s.push('\n');
    for t in trials {
        let e = &t.effects;
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            t.action.name(),
            t.colour.name(),
            t.shape.name(),
            t.size.name(),
            e.obj_vel,
            e.obj_hand_vel,
            e.hand_vel,
            e.contact
        ));
    }
    s
}

fn names(all: impl Iterator<Item = &'static str>) -> String {
    all.collect::<Vec<_>>().join(", ")
}

/// Reads trials written by [`trials_to_csv`], or by a spreadsheet or pandas from them
/// (quoted fields, CRLF line ends, a byte-order mark: see the `tabular` crate).
pub fn trials_from_csv(text: &str) -> Result<Vec<Trial>, TrialsError> {
    let mut records = tabular::records(text, &tabular::Options::data(b','))?.into_iter();
    let header = records.next().ok_or(TrialsError::Empty)?;
    if header.fields.join(",") != CSV_HEADER {
        return Err(TrialsError::Header {
            found: header.fields.join(","),
        });
    }
    let mut out = Vec::new();
    for record in records {
        let line_no = record.line as usize;
        let fields = &record.fields;
        if fields.len() != 8 {
            return Err(TrialsError::FieldCount {
                line: line_no,
                found: fields.len(),
            });
        }
        let bad = |column: &'static str, value: &str, expected: String| TrialsError::Value {
            line: line_no,
            column,
            value: value.to_string(),
            expected,
        };
        let action = Action::from_name(&fields[0]).ok_or_else(|| {
            bad(
                "Action",
                &fields[0],
                names(Action::ALL.iter().map(|a| a.name())),
            )
        })?;
        let colour = Colour::from_name(&fields[1]).ok_or_else(|| {
            bad(
                "Color",
                &fields[1],
                names(Colour::ALL.iter().map(|c| c.name())),
            )
        })?;
        let shape = Shape::from_name(&fields[2])
            .ok_or_else(|| bad("Shape", &fields[2], "circle, box".into()))?;
        let size = Size::from_name(&fields[3]).ok_or_else(|| {
            bad(
                "Size",
                &fields[3],
                names(Size::ALL.iter().map(|s| s.name())),
            )
        })?;
        let mut effects = Effects {
            obj_vel: 0.0,
            obj_hand_vel: 0.0,
            hand_vel: 0.0,
            contact: 0.0,
        };
        for (j, p) in Perception::ALL.into_iter().enumerate() {
            let raw = &fields[4 + j];
            let v: f64 = raw
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| bad(p.name(), raw, "a finite number >= 0".into()))?;
            effects.set(p, v);
        }
        out.push(Trial {
            action,
            colour,
            shape,
            size,
            effects,
        });
    }
    Ok(out)
}

//! The world declaration: parses and validates `world.yaml` (objects, their physical kinds,
//! the robot's hand and actions, noise levels, the trial design and the demonstrator's
//! viewpoint) into a [`World`], with errors that name the line and the field.
//!
//! Physical properties live on *kinds*, one per (shape, size); an object only names its kind
//! and carries a colour label and a sampling weight. So colour is tied to physical objects, as
//! in the real data set, while the dynamics ([`crate::dynamics`]) cannot read it.

use serde::de::{self, Deserializer};
use serde::{Deserialize, Serialize};
use serde_saphyr::Spanned;
use std::path::Path;

use crate::viewpoint::Viewpoint;
use crate::vocab::{Action, Colour, Shape, Size};

/// The default world shipped with the project (`datasets/world.yaml`).
pub const DEFAULT_WORLD_YAML: &str = include_str!("../../datasets/world.yaml");

/// Why a world file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The YAML is malformed, a field is unknown or missing, or a value is out of range.
    #[error("world YAML, line {line}, column {column}: {message}")]
    Yaml {
        line: u64,
        column: u64,
        message: String,
    },
    /// The YAML parsed but its parts do not fit together.
    #[error("world YAML, line {line}, field `{field}`: {message}")]
    Invalid {
        line: u64,
        field: String,
        message: String,
    },
    /// The world file could not be read from disk.
    #[error("cannot read world file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// An error inside a named world file.
    #[error("{path}: {source}")]
    InFile {
        path: String,
        source: Box<WorldError>,
    },
}

/// Global simulation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Length of the effect window after first contact over which the velocities are averaged.
    #[serde(deserialize_with = "positive")]
    pub window_s: f64,
    #[serde(deserialize_with = "positive")]
    pub gravity_m_s2: f64,
    /// Midpoint-rule steps used to average speeds over the window.
    #[serde(deserialize_with = "positive_count")]
    pub quadrature_steps: usize,
}

/// The robot's hand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hand {
    /// Effective moving mass of hand and forearm in an impact.
    #[serde(deserialize_with = "positive")]
    pub mass_kg: f64,
    /// Half-width of the hand's striking face.
    #[serde(deserialize_with = "positive")]
    pub radius_m: f64,
    /// Widest object the open hand can close around.
    #[serde(deserialize_with = "positive")]
    pub aperture_m: f64,
    /// The fingers close around the object when the lateral positioning error is below
    /// `capture_fraction` times half the object's width.
    #[serde(deserialize_with = "fraction")]
    pub capture_fraction: f64,
    /// Normal force of the closed grip.
    #[serde(deserialize_with = "positive")]
    pub grip_force_n: f64,
    /// Mass of the closing fingers (what strikes the object when a closure fails).
    #[serde(deserialize_with = "positive")]
    pub finger_mass_kg: f64,
    /// Closing speed of the fingers.
    #[serde(deserialize_with = "positive")]
    pub finger_speed_m_s: f64,
}

/// The grasp primitive: fast reach, close the hand, lift.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspParams {
    /// Peak hand speed of the reach (the robot's grasp reach is fast).
    #[serde(deserialize_with = "positive")]
    pub reach_speed_m_s: f64,
    /// Hand speed while lifting (or withdrawing after a failed closure).
    #[serde(deserialize_with = "positive")]
    pub lift_speed_m_s: f64,
    /// How long a held object stays in the hand.
    #[serde(deserialize_with = "positive")]
    pub hold_s: f64,
    /// Standard deviation of the lateral positioning error of the reach.
    #[serde(deserialize_with = "positive")]
    pub position_sd_m: f64,
    /// Fraction of the reach speed left when the hand runs into an object too wide to
    /// enclose.
    #[serde(deserialize_with = "fraction")]
    pub bump_speed_fraction: f64,
    /// Contact duration when the closing fingers only bump the object.
    #[serde(deserialize_with = "positive")]
    pub bump_s: f64,
    /// A slipping object leaves the hand after a time uniform in `[slip_min_s, slip_max_s]`.
    #[serde(deserialize_with = "positive")]
    pub slip_min_s: f64,
    #[serde(deserialize_with = "positive")]
    pub slip_max_s: f64,
}

/// The tap primitive: a lateral sweep of the hand through the object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TapParams {
    /// Hand speed of the sweep.
    #[serde(deserialize_with = "positive")]
    pub hand_speed_m_s: f64,
    /// How long the hand keeps sweeping after first contact.
    #[serde(deserialize_with = "positive")]
    pub follow_through_s: f64,
    /// Standard deviation of the aim offset across the sweep direction.
    #[serde(deserialize_with = "positive")]
    pub aim_sd_m: f64,
    /// Contact duration of an impact after which the object separates from the hand.
    #[serde(deserialize_with = "positive")]
    pub impact_s: f64,
    /// Contact duration when the object does not give way and the hand stalls.
    #[serde(deserialize_with = "positive")]
    pub stall_s: f64,
}

/// The touch primitive: a slow approach and a dwell on the object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TouchParams {
    #[serde(deserialize_with = "positive")]
    pub hand_speed_m_s: f64,
    /// How long the hand rests on the object.
    #[serde(deserialize_with = "positive")]
    pub dwell_s: f64,
}

/// Physical properties shared by all objects of one (shape, size).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kind {
    pub shape: Shape,
    pub size: Size,
    /// Diameter of a ball, side of a box.
    #[serde(deserialize_with = "positive")]
    pub width_m: f64,
    #[serde(deserialize_with = "positive")]
    pub mass_kg: f64,
    /// Rolling-resistance coefficient of a ball, sliding-friction coefficient of a box.
    #[serde(deserialize_with = "positive")]
    pub friction: f64,
    /// Coefficient of restitution of a hand impact (0 = the object stays on the hand).
    #[serde(deserialize_with = "fraction_or_zero")]
    pub restitution: f64,
    /// Friction coefficient between fingers and object; an enveloping grip on a ball is
    /// modelled as a high value.
    #[serde(deserialize_with = "positive")]
    pub grip_friction: f64,
    /// Median impact speed below which the object does not give way (static friction, the
    /// dent it rests in).
    #[serde(deserialize_with = "non_negative")]
    pub breakaway_m_s: f64,
}

/// One physical object: a colour label on an object of some kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    pub name: String,
    pub colour: Colour,
    pub shape: Shape,
    pub size: Size,
    /// Relative frequency with which the design puts this object in front of the robot.
    #[serde(deserialize_with = "non_negative")]
    pub weight: f64,
}

/// Noise of the robot's own actuation and perception.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    /// Log-normal spread of the actor's speeds from trial to trial.
    #[serde(deserialize_with = "non_negative")]
    pub actuation_log_sd: f64,
    /// Log-normal spread of the grip's friction force.
    #[serde(deserialize_with = "non_negative")]
    pub grip_log_sd: f64,
    /// Log-normal spread of an object's breakaway speed.
    #[serde(deserialize_with = "non_negative")]
    pub breakaway_log_sd: f64,
    /// Trial-to-trial spread of the restitution (where the object is hit; clamped to [0, 1]).
    #[serde(deserialize_with = "non_negative")]
    pub restitution_sd: f64,
    /// Additive Gaussian noise of the tracked velocities (clamped at zero).
    #[serde(deserialize_with = "non_negative")]
    pub velocity_sd_m_s: f64,
    /// Additive Gaussian noise of the measured contact duration (clamped at zero).
    #[serde(deserialize_with = "non_negative")]
    pub contact_sd_s: f64,
}

/// A rule that removes (action, object) combinations from the design; an absent shape or
/// size matches every shape or size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Exclusion {
    pub action: Action,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<Shape>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<Size>,
}

impl Exclusion {
    /// True when the rule forbids `action` on `object`.
    pub fn forbids(&self, action: Action, object: &Object) -> bool {
        self.action == action
            && self.shape.is_none_or(|s| s == object.shape)
            && self.size.is_none_or(|s| s == object.size)
    }
}

/// How trials are drawn: the action by its weight, then an object by its weight among the
/// objects the exclusions allow for that action.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Design {
    /// Default number of trials.
    pub trials: usize,
    pub action_weights: ActionWeights,
    #[serde(default)]
    pub exclude: Vec<Exclusion>,
}

/// Relative frequencies of the three actions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionWeights {
    #[serde(deserialize_with = "non_negative")]
    pub grasp: f64,
    #[serde(deserialize_with = "non_negative")]
    pub tap: f64,
    #[serde(deserialize_with = "non_negative")]
    pub touch: f64,
}

impl ActionWeights {
    /// The weight of one action.
    pub fn get(&self, action: Action) -> f64 {
        match action {
            Action::Grasp => self.grasp,
            Action::Tap => self.tap,
            Action::Touch => self.touch,
        }
    }
}

/// A validated world.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct World {
    pub physics: Physics,
    pub hand: Hand,
    pub grasp: GraspParams,
    pub tap: TapParams,
    pub touch: TouchParams,
    /// One entry per (shape, size) present among the objects.
    pub kinds: Vec<Kind>,
    pub objects: Vec<Object>,
    pub noise: Noise,
    pub design: Design,
    /// The default external viewpoint of a demonstrator.
    pub viewpoint: Viewpoint,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFile {
    version: Spanned<u32>,
    physics: Physics,
    hand: Hand,
    grasp: GraspParams,
    tap: TapParams,
    touch: TouchParams,
    kinds: Vec<Spanned<Kind>>,
    objects: Vec<Spanned<Object>>,
    noise: Noise,
    design: Spanned<Design>,
    viewpoint: Viewpoint,
}

/// The world-file format version this crate reads.
pub const WORLD_FORMAT_VERSION: u32 = 1;

impl World {
    /// Parses and validates a world from YAML text.
    pub fn from_yaml(text: &str) -> Result<World, WorldError> {
        let file: WorldFile = serde_saphyr::from_str(text).map_err(yaml_error)?;
        if file.version.value != WORLD_FORMAT_VERSION {
            return Err(invalid(
                &file.version,
                "version",
                format!(
                    "unsupported version {}; this build reads version {WORLD_FORMAT_VERSION}",
                    file.version.value
                ),
            ));
        }
        let mut kinds: Vec<Kind> = Vec::new();
        for (i, kind) in file.kinds.iter().enumerate() {
            if kinds
                .iter()
                .any(|k| k.shape == kind.value.shape && k.size == kind.value.size)
            {
                return Err(invalid(
                    kind,
                    &format!("kinds[{i}]"),
                    format!(
                        "a second kind for {} {}; each (shape, size) has one kind",
                        kind.value.shape.name(),
                        kind.value.size.name()
                    ),
                ));
            }
            kinds.push(kind.value.clone());
        }
        if file.objects.is_empty() {
            return Err(WorldError::Invalid {
                line: 0,
                field: "objects".into(),
                message: "the world has no objects; declare at least one".into(),
            });
        }
        let mut objects: Vec<Object> = Vec::new();
        for (i, object) in file.objects.iter().enumerate() {
            let o = &object.value;
            if objects.iter().any(|p| p.name == o.name) {
                return Err(invalid(
                    object,
                    &format!("objects[{i}].name"),
                    format!("duplicate object name `{}`", o.name),
                ));
            }
            if !kinds.iter().any(|k| k.shape == o.shape && k.size == o.size) {
                return Err(invalid(
                    object,
                    &format!("objects[{i}]"),
                    format!(
                        "object `{}` is a {} {} but no kind declares that shape and size",
                        o.name,
                        o.size.name(),
                        o.shape.name()
                    ),
                ));
            }
            objects.push(o.clone());
        }
        let g = &file.grasp;
        if g.slip_min_s > g.slip_max_s {
            return Err(WorldError::Invalid {
                line: 0,
                field: "grasp.slip_min_s".into(),
                message: format!(
                    "slip_min_s ({}) exceeds slip_max_s ({})",
                    g.slip_min_s, g.slip_max_s
                ),
            });
        }
        check_design(&file.design.value, &objects)
            .map_err(|(field, message)| invalid(&file.design, field, message))?;
        Ok(World {
            physics: file.physics,
            hand: file.hand,
            grasp: file.grasp,
            tap: file.tap,
            touch: file.touch,
            kinds,
            objects,
            noise: file.noise,
            design: file.design.value,
            viewpoint: file.viewpoint,
        })
    }

    /// Reads and validates a world file; errors name the file.
    pub fn from_yaml_file(path: &Path) -> Result<World, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
            path: path.display().to_string(),
            source,
        })?;
        World::from_yaml(&text).map_err(|e| WorldError::InFile {
            path: path.display().to_string(),
            source: Box::new(e),
        })
    }

    /// The default world (`datasets/world.yaml`, embedded at build time; the crate's tests
    /// check that it parses).
    pub fn default_world() -> Result<World, WorldError> {
        World::from_yaml(DEFAULT_WORLD_YAML).map_err(|e| WorldError::InFile {
            path: "datasets/world.yaml".into(),
            source: Box::new(e),
        })
    }

    /// Replaces the trial design (and, with `object_weights`, the objects' weights by name),
    /// checking it as [`World::from_yaml`] checks the file's: some action has a positive
    /// weight, and every such action has an object of positive weight left by the exclusions.
    pub fn with_design(
        mut self,
        design: Design,
        object_weights: &[(String, f64)],
    ) -> Result<World, WorldError> {
        let bad = |field: &str, message: String| WorldError::Invalid {
            line: 0,
            field: field.to_string(),
            message,
        };
        for (name, weight) in object_weights {
            if !(weight.is_finite() && *weight >= 0.0) {
                return Err(bad(
                    &format!("object_weights.{name}"),
                    format!("expected a finite number >= 0, found {weight}"),
                ));
            }
            let names: Vec<String> = self.objects.iter().map(|o| o.name.clone()).collect();
            let object = self
                .objects
                .iter_mut()
                .find(|o| o.name == *name)
                .ok_or_else(|| {
                    bad(
                        "object_weights",
                        format!("no object `{name}`; the objects are {}", names.join(", ")),
                    )
                })?;
            object.weight = *weight;
        }
        check_design(&design, &self.objects).map_err(|(field, message)| bad(field, message))?;
        self.design = design;
        Ok(self)
    }

    /// The physical kind of a (shape, size), if declared.
    pub fn kind(&self, shape: Shape, size: Size) -> Option<&Kind> {
        self.kinds
            .iter()
            .find(|k| k.shape == shape && k.size == size)
    }

    /// Looks an object up by name.
    pub fn object(&self, name: &str) -> Option<&Object> {
        self.objects.iter().find(|o| o.name == name)
    }
}

/// The design checks shared by the world file and [`World::with_design`]: (field, message).
fn check_design(design: &Design, objects: &[Object]) -> Result<(), (&'static str, String)> {
    let total_action_weight: f64 = Action::ALL
        .iter()
        .map(|&a| design.action_weights.get(a))
        .sum();
    if total_action_weight <= 0.0 {
        return Err((
            "design.action_weights",
            "all action weights are zero; give at least one a positive weight".into(),
        ));
    }
    for action in Action::ALL {
        if design.action_weights.get(action) > 0.0 {
            let allowed: f64 = objects
                .iter()
                .filter(|o| !design.exclude.iter().any(|e| e.forbids(action, o)))
                .map(|o| o.weight)
                .sum();
            if allowed <= 0.0 {
                return Err((
                    "design",
                    format!(
                        "action {} has a positive weight but the exclusions leave it no \
                         object of positive weight",
                        action.name()
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn invalid<T>(span: &Spanned<T>, field: &str, message: String) -> WorldError {
    WorldError::Invalid {
        line: span.referenced.line(),
        field: field.to_string(),
        message,
    }
}

fn yaml_error(e: serde_saphyr::Error) -> WorldError {
    let (line, column) = e
        .location()
        .map(|l| (l.line(), l.column()))
        .unwrap_or((0, 0));
    WorldError::Yaml {
        line,
        column,
        // Without the source snippet: an error never quotes the file's lines.
        message: e.without_snippet().to_string(),
    }
}

pub(crate) fn positive<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(de::Error::custom(format!(
            "expected a finite number > 0, found {v}"
        )))
    }
}

pub(crate) fn non_negative<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(de::Error::custom(format!(
            "expected a finite number >= 0, found {v}"
        )))
    }
}

pub(crate) fn fraction<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(de::Error::custom(format!(
            "expected a number in (0, 1], found {v}"
        )))
    }
}

pub(crate) fn fraction_or_zero<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let v = f64::deserialize(d)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(de::Error::custom(format!(
            "expected a number in [0, 1], found {v}"
        )))
    }
}

fn positive_count<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    let v = usize::deserialize(d)?;
    if v > 0 {
        Ok(v)
    } else {
        Err(de::Error::custom("expected a whole number > 0, found 0"))
    }
}

//! Discretization: one optimal 1-D k-means per perception, fitted on the robot's own trials,
//! with clusters named in centroid order (slow/medium/fast, slow/fast, short/long); the
//! fitted [`ClusterModel`] then labels any effects, so demonstrations are discretized with
//! the robot's own clusters. Also reads and writes discrete trials in the Baltazar format.
//!
//! Baltazar format: tab-separated, header `Exp Action Color Shape Size ObjVel ObjHandVel
//! HandVel Contact`, one trial a line, state names as in `variables.tsv` (`circle`/`box`).
//!
//! Cluster model JSON: `{"variables": [{"name": "ObjVel", "states": ["slow", ...],
//! "centroids": [..ascending..]}, ...]}` with the four perceptions in column order.

use serde::{Deserialize, Serialize};

use crate::dynamics::Effects;
use crate::kmeans::{KMeansError, kmeans_1d, nearest};
use crate::trials::Trial;
use crate::vocab::{Action, Colour, Perception, Shape, Size};

/// The states of each perception, in centroid order; `k` is the number of states.
/// Defaults to the Baltazar names (k = 3, 3, 2, 2).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscretizationSpec {
    #[serde(rename = "ObjVel")]
    pub obj_vel: Vec<String>,
    #[serde(rename = "ObjHandVel")]
    pub obj_hand_vel: Vec<String>,
    #[serde(rename = "HandVel")]
    pub hand_vel: Vec<String>,
    #[serde(rename = "Contact")]
    pub contact: Vec<String>,
}

impl Default for DiscretizationSpec {
    fn default() -> Self {
        let names = |p: Perception| p.default_states().iter().map(|s| s.to_string()).collect();
        DiscretizationSpec {
            obj_vel: names(Perception::ObjVel),
            obj_hand_vel: names(Perception::ObjHandVel),
            hand_vel: names(Perception::HandVel),
            contact: names(Perception::Contact),
        }
    }
}

impl DiscretizationSpec {
    /// The state names of one perception.
    pub fn states(&self, p: Perception) -> &[String] {
        match p {
            Perception::ObjVel => &self.obj_vel,
            Perception::ObjHandVel => &self.obj_hand_vel,
            Perception::HandVel => &self.hand_vel,
            Perception::Contact => &self.contact,
        }
    }

    /// Checks that every perception has at least one state and no repeated name.
    pub fn validate(&self) -> Result<(), DiscretizeError> {
        for p in Perception::ALL {
            let states = self.states(p);
            if states.is_empty() {
                return Err(DiscretizeError::Spec {
                    variable: p.name(),
                    message: "no states declared; list at least one state name".into(),
                });
            }
            for (i, s) in states.iter().enumerate() {
                if states[..i].contains(s) {
                    return Err(DiscretizeError::Spec {
                        variable: p.name(),
                        message: format!("state `{s}` is listed twice"),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Why discretization failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiscretizeError {
    #[error("discretization of {variable}: {message}")]
    Spec {
        variable: &'static str,
        message: String,
    },
    #[error("clustering {variable}: {source}")]
    KMeans {
        variable: &'static str,
        source: KMeansError,
    },
    #[error("cluster model JSON: {0}")]
    Json(String),
    #[error(
        "cluster model: variable {index} must be {expected} with {states} states and as many ascending centroids: {message}"
    )]
    Model {
        index: usize,
        expected: &'static str,
        states: usize,
        message: String,
    },
}

/// The clusters of one perception.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusteredVariable {
    pub name: String,
    pub states: Vec<String>,
    pub centroids: Vec<f64>,
}

/// The robot's own clusters for the four perceptions, in column order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterModel {
    pub variables: Vec<ClusteredVariable>,
}

/// Discrete effects: the state index of each perception in column order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct DiscreteEffects(pub [usize; 4]);

impl DiscreteEffects {
    /// The state index of one perception.
    pub fn get(&self, p: Perception) -> usize {
        self.0[p.index()]
    }
}

/// A discretized trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiscreteTrial {
    /// The experiment number (1-based row number when produced here).
    pub exp: usize,
    pub action: Action,
    pub colour: Colour,
    pub shape: Shape,
    pub size: Size,
    pub effects: DiscreteEffects,
}

impl ClusterModel {
    /// Fits one optimal k-means per perception on `trials` (the robot's own).
    pub fn fit(
        trials: &[Trial],
        spec: &DiscretizationSpec,
    ) -> Result<ClusterModel, DiscretizeError> {
        spec.validate()?;
        let mut variables = Vec::with_capacity(4);
        for p in Perception::ALL {
            let values: Vec<f64> = trials.iter().map(|t| t.effects.get(p)).collect();
            let states = spec.states(p).to_vec();
            let fit =
                kmeans_1d(&values, states.len()).map_err(|source| DiscretizeError::KMeans {
                    variable: p.name(),
                    source,
                })?;
            variables.push(ClusteredVariable {
                name: p.name().to_string(),
                states,
                centroids: fit.centroids,
            });
        }
        Ok(ClusterModel { variables })
    }

    /// Checks the structure of a model (after reading it).
    pub fn validate(&self) -> Result<(), DiscretizeError> {
        let bad = |index: usize, message: String| {
            let expected = Perception::ALL.get(index).map_or("(none)", |p| p.name());
            let states = self.variables.get(index).map_or(0, |v| v.states.len());
            DiscretizeError::Model {
                index,
                expected,
                states,
                message,
            }
        };
        if self.variables.len() != 4 {
            return Err(bad(
                self.variables.len().min(4),
                format!("found {} variables, expected 4", self.variables.len()),
            ));
        }
        for (i, (v, p)) in self.variables.iter().zip(Perception::ALL).enumerate() {
            if v.name != p.name() {
                return Err(bad(i, format!("found name `{}`", v.name)));
            }
            if v.states.is_empty() || v.states.len() != v.centroids.len() {
                return Err(bad(
                    i,
                    format!(
                        "{} states but {} centroids",
                        v.states.len(),
                        v.centroids.len()
                    ),
                ));
            }
            if v.centroids.iter().any(|c| !c.is_finite())
                || v.centroids.windows(2).any(|w| w[0] > w[1])
            {
                return Err(bad(i, "centroids are not finite and ascending".into()));
            }
        }
        Ok(())
    }

    /// The state names as a spec (for writing tables).
    pub fn spec(&self) -> DiscretizationSpec {
        let states = |i: usize| {
            self.variables
                .get(i)
                .map_or(Vec::new(), |v| v.states.clone())
        };
        DiscretizationSpec {
            obj_vel: states(0),
            obj_hand_vel: states(1),
            hand_vel: states(2),
            contact: states(3),
        }
    }

    /// The state index of one value of one perception (nearest centroid, ties to the lower).
    pub fn assign_value(&self, p: Perception, x: f64) -> usize {
        self.variables
            .get(p.index())
            .map_or(0, |v| nearest(&v.centroids, x))
    }

    /// Discretizes continuous effects with these clusters.
    pub fn assign(&self, effects: &Effects) -> DiscreteEffects {
        DiscreteEffects(Perception::ALL.map(|p| self.assign_value(p, effects.get(p))))
    }

    /// Discretizes trials; `exp` numbers them from 1.
    pub fn discretize(&self, trials: &[Trial]) -> Vec<DiscreteTrial> {
        trials
            .iter()
            .enumerate()
            .map(|(i, t)| DiscreteTrial {
                exp: i + 1,
                action: t.action,
                colour: t.colour,
                shape: t.shape,
                size: t.size,
                effects: self.assign(&t.effects),
            })
            .collect()
    }

    /// Canonical JSON (pretty, fixed field order, shortest round-trip floats).
    pub fn to_json(&self) -> String {
        // Serializing plain structs of strings and finite floats cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Reads and validates a model written by [`ClusterModel::to_json`].
    pub fn from_json(text: &str) -> Result<ClusterModel, DiscretizeError> {
        let model: ClusterModel = serde_json::from_str(text).map_err(|e| {
            DiscretizeError::Json(format!("line {}, column {}: {e}", e.line(), e.column()))
        })?;
        model.validate()?;
        Ok(model)
    }
}

/// The header of Baltazar trial tables.
pub const BALTAZAR_HEADER: [&str; 9] = [
    "Exp",
    "Action",
    "Color",
    "Shape",
    "Size",
    "ObjVel",
    "ObjHandVel",
    "HandVel",
    "Contact",
];

/// Why a Baltazar table could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("trial table is empty; expected the header `{}`", BALTAZAR_HEADER.join(" "))]
    Empty,
    #[error("trial table: the header must be `{}` (tab-separated), found `{found}`", BALTAZAR_HEADER.join(" "))]
    Header { found: String },
    #[error("trial table, line {line}: expected 9 tab-separated fields, found {found}")]
    FieldCount { line: usize, found: usize },
    #[error(
        "trial table, line {line}, column {column}: `{value}` is not valid; expected one of {expected}"
    )]
    Value {
        line: usize,
        column: &'static str,
        value: String,
        expected: String,
    },
}

/// Writes discrete trials as a Baltazar table with the state names of `spec`.
pub fn write_baltazar(trials: &[DiscreteTrial], spec: &DiscretizationSpec) -> String {
    let mut s = BALTAZAR_HEADER.join("\t");
    s.push('\n');
    for t in trials {
        let mut fields = vec![
            t.exp.to_string(),
            t.action.name().to_string(),
            t.colour.name().to_string(),
            t.shape.name().to_string(),
            t.size.name().to_string(),
        ];
        for p in Perception::ALL {
            let states = spec.states(p);
            let idx = t.effects.get(p);
            fields.push(states.get(idx).cloned().unwrap_or_else(|| idx.to_string()));
        }
        s.push_str(&fields.join("\t"));
        s.push('\n');
    }
    s
}

/// Reads a Baltazar table (tab- or whitespace-separated; `\r` tolerated) whose effect states
/// are those of `spec`.
pub fn read_baltazar(
    text: &str,
    spec: &DiscretizationSpec,
) -> Result<Vec<DiscreteTrial>, TableError> {
    let mut lines = text.lines().enumerate();
    let (_, header) = lines.next().ok_or(TableError::Empty)?;
    let head: Vec<&str> = header.split_whitespace().collect();
    if head != BALTAZAR_HEADER {
        return Err(TableError::Header {
            found: header.trim_end().to_string(),
        });
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let line_no = i + 1;
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        if fields.len() != 9 {
            return Err(TableError::FieldCount {
                line: line_no,
                found: fields.len(),
            });
        }
        let bad = |column: &'static str, value: &str, expected: String| TableError::Value {
            line: line_no,
            column,
            value: value.to_string(),
            expected,
        };
        let exp: usize = fields[0]
            .parse()
            .map_err(|_| bad("Exp", fields[0], "a whole number".into()))?;
        let join = |v: Vec<&str>| v.join(", ");
        let action = Action::from_name(fields[1]).ok_or_else(|| {
            bad(
                "Action",
                fields[1],
                join(Action::ALL.map(|a| a.name()).to_vec()),
            )
        })?;
        let colour = Colour::from_name(fields[2]).ok_or_else(|| {
            bad(
                "Color",
                fields[2],
                join(Colour::ALL.map(|c| c.name()).to_vec()),
            )
        })?;
        let shape = Shape::from_name(fields[3])
            .ok_or_else(|| bad("Shape", fields[3], "circle, box".into()))?;
        let size = Size::from_name(fields[4]).ok_or_else(|| {
            bad(
                "Size",
                fields[4],
                join(Size::ALL.map(|s| s.name()).to_vec()),
            )
        })?;
        let mut effects = [0usize; 4];
        for (j, p) in Perception::ALL.into_iter().enumerate() {
            let states = spec.states(p);
            let value = fields[5 + j];
            effects[j] = states
                .iter()
                .position(|s| s == value)
                .ok_or_else(|| bad(p.name(), value, states.join(", ")))?;
        }
        out.push(DiscreteTrial {
            exp,
            action,
            colour,
            shape,
            size,
            effects: DiscreteEffects(effects),
        });
    }
    Ok(out)
}

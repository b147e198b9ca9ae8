//! The affordance network of the paper as data (docs/modelling.md §1): the
//! eight variables with their states in the declared order of the Baltazar
//! data set, the two published candidate structures S1 and S2, and the root
//! constraint under which structure MCMC leaves Color isolated. The same
//! structures are in `tests/fixtures/affordance_structures.json` for stages
//! that declare them in YAML.

use crate::dag::Dag;
use crate::dataset::Variable;
use crate::error::Result;
use crate::search::Constraints;

/// Variables and states, in index order (as in the data set's `variables.tsv`).
pub const VARIABLES: &[(&str, &[&str])] = &[
    ("Action", &["grasp", "tap", "touch"]),
    ("Color", &["green1", "green2", "yellow", "blue"]),
    ("Shape", &["circle", "box"]),
    ("Size", &["small", "medium", "big"]),
    ("ObjVel", &["slow", "medium", "fast"]),
    ("ObjHandVel", &["slow", "medium", "fast"]),
    ("HandVel", &["slow", "fast"]),
    ("Contact", &["short", "long"]),
];

/// S1, the older (M08-era) structure of S12's `BNSetDefaults.m` (docs/modelling.md §1).
pub const S1_ARCS: &[(&str, &str)] = &[
    ("Action", "HandVel"),
    ("Action", "ObjHandVel"),
    ("Action", "Contact"),
    ("Shape", "ObjHandVel"),
    ("Shape", "Contact"),
    ("Size", "ObjHandVel"),
    ("HandVel", "ObjVel"),
    ("ObjHandVel", "ObjVel"),
    ("ObjHandVel", "Contact"),
    ("Contact", "ObjVel"),
];

/// S2, the structure "learned from data" in S12's `BNSetDefaults.m` (docs/modelling.md §1).
pub const S2_ARCS: &[(&str, &str)] = &[
    ("Action", "ObjVel"),
    ("Action", "ObjHandVel"),
    ("Action", "HandVel"),
    ("Action", "Contact"),
    ("Shape", "ObjVel"),
    ("Shape", "Contact"),
    ("Size", "ObjVel"),
    ("ObjVel", "ObjHandVel"),
    ("ObjHandVel", "Contact"),
];

/// Actions and object features: forced root nodes for structure learning.
pub const ROOT_NODES: &[&str] = &["Action", "Color", "Shape", "Size"];

/// The eight variables as [`Variable`]s (usable as `ReadOptions::states`).
pub fn variables() -> Vec<Variable> {
    VARIABLES
        .iter()
        .map(|(name, states)| Variable::new(*name, states.iter().copied()))
        .collect()
}

/// S1 over `variables` (matched by name).
pub fn structure_s1(variables: &[Variable]) -> Result<Dag> {
    Dag::from_named_arcs(variables, S1_ARCS)
}

/// S2 over `variables` (matched by name).
pub fn structure_s2(variables: &[Variable]) -> Result<Dag> {
    Dag::from_named_arcs(variables, S2_ARCS)
}

/// The root constraint of docs/modelling.md §1 (no arcs into actions or object features).
pub fn root_constraints() -> Constraints {
    Constraints {
        root_nodes: ROOT_NODES.iter().map(|s| s.to_string()).collect(),
        ..Constraints::default()
    }
}

//! Affordance stages (issue 4, and issue 6 item 1): the first half of the paper as pipeline
//! stage kinds, thin adapters over `robotworld`, `bayesnet`, `taskmodel`, `figures` and
//! `archive`.
//!
//! | kind | job |
//! |---|---|
//! | `simulate_trials` | the robot's own trials in the simulated world, continuous CSV |
//! | `discretize` | k-means per perception: discrete trials (Baltazar TSV), cluster model |
//! | `import_trials` | real discrete trials (Baltazar TSV) in place of simulation |
//! | `learn_affordances` | constrained structure MCMC or S1/S2/arcs; network JSON/BIF, Fig. 4, Fig. 2 uses |
//! | `update_affordances` | online update of a learned network with new trials |
//! | `recognition` | own-view leave-one-out and external-view recognition, confusion and errors |
//! | `recognition_point` | external-view errors with the viewpoint noise / demonstrator speed scaled |
//! | `recognition_sensitivity` | those points as a table and charts, band and calibrated default marked |
//! | `record_demonstrations` | a simulated demonstrator performs a task policy; MCAP + recognised pairs |
//! | `import_demonstrations` | a user's demonstrations (MCAP, YAML, CSV) as recognised pairs |

pub(crate) mod common;
pub mod demonstrations;
pub mod discretize;
pub mod import;
pub mod infer;
pub mod learn;
pub mod recognition;
pub mod recognition_sweep;
pub mod simulate;
pub mod update;

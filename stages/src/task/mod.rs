//! Task stages (issue 5): the second half of the paper (Sec. III–V) as pipeline stage kinds,
//! thin adapters over `taskmodel`, `irl`, `bayesnet` and `figures`.
//!
//! | kind | job |
//! |---|---|
//! | `extract_transitions` | the affordance network's effect predictions → the task's `P[a][x][y]`, outcome table, projection report, Fig. 6 diagrams |
//! | `table1` | Table I: Exp. 1 (Demo1) and Exp. 2 (Demo2) by BIRL, the paper's columns beside ours, counts over seeds |
//! | `fig7` | Fig. 7: Table I's learned policy executed in the simulated world: strip, MCAP, success over rollouts |
//! | `fig9_trial` | one Fig. 9 trial: 45 noisy pairs from three optimal policies, BIRL, fraction of wrong actions |
//! | `fig9` | all trials → mean and spread per error rate, table and plot with the paper's statement |
//! | `fig9_models` | Fig. 9 under the uniform and the confusion error model, one plot and one table |
//! | `imitate` | the end-to-end experiment: pairs recognised from the simulated demonstrator → BIRL → policy |
//! | `undemonstrated` | each demonstrated state left out in turn: what is learned there, optimal or not, over seeds |
//! | `held_out` | several states left out at once, on the extracted model and on one with no knowledge of the objects |
//! | `experimentation_run` | BIRL on a deliberately inaccurate model, then acting in the simulated world and replanning |
//! | `experimentation` | those runs → states correct and value loss against episodes, per inaccuracy level |
//! | `experimentation_network_run` | the same through the affordance network: perceived trials added to its counts, the task model extracted again |
//! | `experimentation_compare` | both kinds of runs → before/after acting per level, count model beside network, with intervals |
//! | `report` | every result and figure in one Markdown and one self-contained HTML report, with hashes |
//!
//! The BIRL settings (`eta`, `gamma`, `rmax`, `delta`, `steps`) default to docs/modelling.md §5 in
//! every kind that learns; `pipeline.yaml` passes them from shared `params:`.

pub mod common;
pub mod confusion;
pub mod experimentation;
pub mod experimentation_compare;
pub mod experimentation_network;
pub mod extract;
pub mod fig7;
pub mod fig9;
pub mod fig9_models;
pub mod held_out;
pub mod imitate;
pub mod paper;
pub mod provenance;
pub mod report;
mod report_experimentation;
mod report_limits;
pub mod table1;
pub mod undemonstrated;

//! The stage kinds of the `stages` crate, each run in memory through
//! `engine::kind::testing::run_kind` against independent truth: the affordance half (simulation,
//! discretisation, learning, recognition and its sweep, statistics over seeds, the real
//! Baltazar trials when `BALTAZAR_DATA` names them) and the task half (extraction, Table I,
//! Fig. 7, Fig. 9, imitation, undemonstrated states, experimentation, the report). One test
//! binary for the crate, one module per area: `cargo test --release -p stages --test stages
//! task_fig9::`; `task_` or `affordance_` selects a half.

mod affordance_common;
mod task_common;

mod affordance_bag;
mod affordance_baltazar;
mod affordance_recognition_sweep;
mod affordance_stages;
mod affordance_statistics;
mod robustness;
mod task_experimentation;
mod task_experimentation_network;
mod task_extract;
mod task_fig7;
mod task_fig9;
mod task_held_out;
mod task_imitate;
mod task_report;
mod task_table1;
mod task_undemonstrated;

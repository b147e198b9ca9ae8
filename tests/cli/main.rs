//! The `pipeline` binary end to end: one test binary for the package, one module per area
//! (each was a test binary of its own; the module keeps the file's name, so a test is
//! `slurm::verify_rerun_through_slurm_recomputes_and_compares`). Run one area with
//! `cargo test --release --test cli slurm::`, the ignored tests of one with
//! `cargo test --release --test cli slurm:: -- --ignored`.

mod common;

mod archive_affordances;
mod archive_cli;
mod archive_memory;
mod behaviour;
mod book;
mod build_once;
mod cli_habits;
mod code_identity;
mod command;
mod command_safety;
mod errors;
mod examples_affordance;
mod experiments;
mod faults;
mod first_hour;
mod hidden;
mod init;
mod inspect_summary;
mod lab;
mod learn_cli;
mod limits;
mod link;
mod lock_warn_promote;
mod noop;
mod remote_http;
mod remote_s3;
mod ros2;
mod rough_edges;
mod safety;
mod science_cli;
mod second_hour;
mod slurm;
mod slurm_resources;
mod trust_remote;
mod ui;

//! Execution: the runner walks the plan's stages as their dependencies finish, keys and
//! probes each instance ([`probe`]) and hands what must run to an executor ([`executor`]):
//! threads of this process ([`local`]) or SLURM jobs ([`slurm`], [`worker`]), all ending in
//! [`instance::run_instance`] (which reads an input object once per run: [`objects`]).

pub mod executor;
pub mod instance;
pub mod local;
pub mod objects;
pub mod probe;
pub mod runner;
pub mod slurm;
pub mod slurm_cli;
pub mod worker;

use crate::store::lock::InstanceRecord;
use std::collections::BTreeMap;

/// What happened to one instance.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Not needed by the targets of this run.
    NotInRun,
    Cached,
    Executed,
    Failed(String),
    Skipped(String),
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::NotInRun => "not_in_run",
            Status::Cached => "cached",
            Status::Executed => "executed",
            Status::Failed(_) => "failed",
            Status::Skipped(_) => "skipped",
        }
    }
}

#[derive(Debug, Clone)]
pub struct InstanceResult {
    pub status: Status,
    /// Key, params, seed, inputs and outputs; present for Cached and Executed.
    pub record: Option<InstanceRecord>,
    pub metrics: BTreeMap<String, f64>,
    pub duration_ms: Option<f64>,
    /// The execution's log (a command's stdout and stderr), if the kind kept one.
    pub log: Option<String>,
}

impl InstanceResult {
    /// The result of an instance nothing has been decided about (or that the run does not
    /// need).
    pub fn not_in_run() -> Self {
        InstanceResult {
            status: Status::NotInRun,
            record: None,
            metrics: BTreeMap::new(),
            duration_ms: None,
            log: None,
        }
    }
}

//! What a run leaves behind: the lock it builds ([`lock`]), the published results
//! ([`publish`]), the run record ([`run_record`]), metrics per stage ([`metrics`]),
//! experiments ([`experiment`]) and the no-op record ([`noop`]).

pub mod experiment;
pub mod lock;
pub mod metrics;
pub mod noop;
pub mod publish;
pub mod run_record;

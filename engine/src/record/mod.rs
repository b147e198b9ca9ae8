//! What a run leaves behind: the lock it builds ([`lock`]), the published results
//! ([`publish`]), the run record ([`run_record`]), metrics per stage ([`metrics`]),
//! experiments ([`experiment`]), the no-op record ([`noop`]) and the live event stream
//! ([`event_log`]).

pub mod event_log;
pub mod experiment;
pub mod lock;
pub mod metrics;
pub mod noop;
pub mod publish;
pub mod run_record;

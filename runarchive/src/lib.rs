//! `runarchive`: the adapter between the engine and MCAP run archives, beside `remote/`.
//!
//! The engine knows nothing of MCAP, and `archive/` knows nothing of the engine (plain data
//! in, bytes out); this crate joins them:
//! - [`write`]: the latest run of a workspace (its run record, lock, file inputs and
//!   artifacts, `engine::record::run_record::run_bundle`) as one [`archive::RunArchive`],
//!   written where it destroys nothing ([`output`]); events in a canonical order
//!   ([`events`]), so that two workspaces that run the same pipeline get the same bytes but
//!   for the environment and the durations;
//! - [`rerun`]: an archive restored into a fresh workspace, its pipeline re-executed and
//!   every output compared with the archived hashes (the reviewer's check).
//!
//! Each returns a typed report; the command line renders it.

pub mod error;
pub mod events;
pub mod output;
pub mod rerun;
pub mod write;

pub use error::RunArchiveError;
pub use rerun::{RerunOptions, RerunReport, rerun};
pub use write::{ArchiveOptions, ArchiveSummary, archive_workspace};

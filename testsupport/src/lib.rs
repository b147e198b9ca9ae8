//! What the workspace's integration tests share, so each suite says only what it tests.
//!
//! - [`Binary`] and [`Run`]: a program under test (the root suite passes
//!   `env!("CARGO_BIN_EXE_pipeline")`), run in a directory, its exit code and output kept.
//! - [`Ws`]: a temporary workspace holding a `pipeline.yaml`, with the binary run inside it.
//! - [`files`]: digests and directory walks (`blake3_hex`, `files_below`, `copy_tree`).
//! - [`prerequisite`]: what some tests need and a fresh clone lacks (the Baltazar trials,
//!   Python with packages, any program): missing, it fails the test under `CI=true` and is
//!   reported and skipped elsewhere. The tests that need one are also `#[ignore]`d with a
//!   reason, so the README's test command lists them as ignored.
//! - [`memory`]: a program's peak resident set size, to bound what a command holds.
//! - [`servers`]: nginx with WebDAV and moto's S3 server for the remote-cache tests;
//!   [`hostile`]: a std-only HTTP remote that drips, floods or serves forged entries.
//! - [`ui`]: `pipeline ui` started on a free port, asked over HTTP, its event stream read;
//!   [`webdriver`]: a headless Chromium driven over WebDriver for the browser tests.
//!
//! A dev-dependency only (`publish = false`): no library or binary of the workspace uses it.

mod binary;
pub mod files;
pub mod hostile;
pub mod memory;
pub mod prerequisite;
pub mod servers;
pub mod ui;
pub mod webdriver;
mod workspace;

pub use binary::{Binary, Run};
pub use files::blake3_hex;
pub use workspace::Ws;

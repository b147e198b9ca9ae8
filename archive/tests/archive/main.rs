//! The `archive` crate against independent truth: run archives and demonstrations files
//! written and read back, a corpus of damaged and foreign MCAP files (`tests/corpus/`, read
//! from the package directory), restore layouts, property tests, and the reference Python
//! `mcap` reader (ignored: it needs `python3 -m pip install mcap jsonschema`). One test binary
//! for the crate, one module per area: `cargo test --release -p archive --test archive
//! corpus::`.

mod common;

mod corpus;
mod damage;
mod demonstrations;
mod proptests;
mod python_interop;
mod restore;
mod run_archive;

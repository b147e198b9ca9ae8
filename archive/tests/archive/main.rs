//! The `archive` crate against independent truth: run archives and demonstrations files
//! written and read back, a corpus of damaged and foreign MCAP files (`tests/corpus/`, read
//! from the package directory) and of files from the reference Python writers, ROS 2 bags
//! and CDR, the Foxglove views, restore layouts, property tests, and the reference Python
//! `mcap` reader (ignored: it needs `python3 -m pip install mcap mcap-ros2-support
//! jsonschema`; the check of the Foxglove schemas against their npm package needs npm). One test binary
//! for the crate, one module per area: `cargo test --release -p archive --test archive
//! corpus::`.

mod common;

mod corpus;
mod damage;
mod demonstrations;
mod foxglove;
mod from_file;
mod proptests;
mod python_corpus;
mod python_interop;
mod restore;
mod ros2;
mod run_archive;
mod to_file;

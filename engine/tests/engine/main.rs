//! The engine's integration tests: one test binary for the crate, one module per area (each
//! was a test binary of its own; the module keeps the file's name, so a test is
//! `layering::every_import_points_to_an_earlier_phase`). Run one area with
//! `cargo test --release -p engine --test engine layering::`.

mod inputs;
mod layering;
mod library;
mod remote;

//! The `robotworld` crate against independent truth: the world file and its errors, 1-D
//! k-means, the simulated trials and their calibration against the real Baltazar trials
//! (ignored: they need `BALTAZAR_DATA`), and recognition. One test binary for the crate,
//! one module per area: `cargo test --release -p robotworld --test robotworld kmeans::`.

mod calibration;
mod kmeans;
mod recognition;
mod simulation;
mod world_yaml;

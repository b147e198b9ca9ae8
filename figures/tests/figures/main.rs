//! The `figures` crate against checks that do not trust it: SVG parsed as XML (roxmltree),
//! PNG decoded (png), layouts and their legibility measured from the drawing, and the report
//! renderer. One test binary for the crate, one module per area: `cargo test --release -p
//! figures --test figures legibility::`.

mod common;

mod layout;
mod legibility;
mod render;
mod report;

//! Operations: one module per command, each returning a typed report that the CLI renders
//! (text or `--json`).

pub mod noop;

//! Operations: one module per command, each returning a typed report that the CLI renders
//! (text or `--json`): [`run`], [`sweep`] (`exp run SWEEP`), [`status`], [`verify`],
//! [`show`], [`dag`], [`gc`], [`transfer`] (push, pull), [`promote`] (`exp promote`),
//! [`noop`] (the no-op fast path of run and status), [`schema`] (the pipeline file's JSON
//! Schema) and [`exp`] (experiment rows, `exp diff`, the data `exp plot` draws); [`pending`]
//! settles what an interrupted promote or write left.

pub mod dag;
pub mod exp;
pub mod gc;
pub mod noop;
pub mod pending;
pub mod promote;
pub mod run;
pub mod schema;
pub mod secrets;
pub mod show;
pub mod status;
pub mod sweep;
pub mod transfer;
pub mod verify;

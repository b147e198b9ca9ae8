//! `ui`: a read-only browser view of a pipeline workspace (`pipeline ui`). One job: serve
//! (or write, `--static`) pages of the workspace: the stage graph coloured by state and
//! updated live from the run event logs (`/`), each stage's params, inputs, outputs and last
//! run (`/stages/NAME`), the experiments side by side with diff and plot (`/experiments`),
//! and the report (`/report`).
//!
//! Pages are HTML rendered here, usable with scripts off; one embedded script adds sorting,
//! filtering, live updates and picking. Nothing is loaded from another host, and every path
//! a request names is kept inside the workspace ([`paths`]).

pub mod html;
pub mod http;
pub mod live;
pub mod pages;
pub mod paths;
pub mod server;
pub mod snapshot;
pub mod state;
pub mod static_site;

pub use server::{bind, serve};
pub use state::{Ctx, UiError};
pub use static_site::{StaticReport, write_static};

//! `pipeline ui [--port P] [--bind ADDR] [--open] [--static DIR]`: the browser view of the
//! workspace (the `ui` crate): served on 127.0.0.1 until Ctrl-C, or written as files.

use crate::Global;
#[cfg(feature = "ui")]
use crate::error::Outcome;
use crate::error::{CliError, CmdResult};
use engine::Registry;
use std::net::IpAddr;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The port to listen on (0: any free port; the URL is printed either way).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// The address to listen on. Anything but a loopback address lets other machines read
    /// the workspace's results (a warning is printed).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Open the page in a browser (xdg-open, when it is installed).
    #[arg(long, conflicts_with = "static_dir")]
    pub open: bool,
    /// Write the pages into DIR as files instead of serving them (for a cluster reached over
    /// SSH, or CI artifacts): no live updates and no diff of two chosen experiments.
    #[arg(long = "static", value_name = "DIR")]
    pub static_dir: Option<PathBuf>,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let ws = engine::Workspace::for_pipeline_file(&super::pipeline_file(g)?);
    run(g, reg, ws, a)
}

#[cfg(feature = "ui")]
fn run(g: &Global, reg: &Registry, ws: engine::Workspace, a: Args) -> CmdResult {
    let ctx = ::ui::Ctx::new(ws, reg, g.plan_options());
    if let Some(dir) = &a.static_dir {
        let report = ::ui::write_static(&ctx, dir).map_err(ui_error)?;
        if g.json {
            super::print_json(&report);
        } else if !g.quiet {
            eprintln!(
                "wrote {} pages and {} files under {}/ (open index.html)",
                report.pages,
                report.files,
                dir.display()
            );
        }
        return Ok(Outcome::Success);
    }
    if !a.bind.is_loopback() {
        eprintln!(
            "warning: listening on {}: anyone who can reach this machine on port {} can read this workspace's results",
            a.bind, a.port
        );
    }
    let listener = ::ui::bind((a.bind, a.port).into()).map_err(ui_error)?;
    let addr = listener
        .local_addr()
        .map_err(|e| CliError::Usage(format!("cannot read the listening address: {e}")))?;
    let url = format!("http://{addr}/");
    // The URL goes to stdout (a script reads it); the rest to stderr.
    println!("{url}");
    if !g.quiet {
        eprintln!("serving {} read-only; Ctrl-C stops", ctx.ws.dir.display());
    }
    if a.open {
        open_browser(&url);
    }
    ::ui::serve(&ctx, &listener);
    Ok(Outcome::Success)
}

#[cfg(feature = "ui")]
fn ui_error(e: ::ui::UiError) -> CliError {
    match e {
        ::ui::UiError::Engine(e) => CliError::from(e),
        ::ui::UiError::Pipeline(e) => CliError::from(engine::EngineError::Pipeline(e)),
        ::ui::UiError::Io(e) => CliError::Failed(e),
    }
}

/// Starts xdg-open on `url` if it is installed; says so if not.
#[cfg(feature = "ui")]
fn open_browser(url: &str) {
    let started = std::process::Command::new("xdg-open")
        .arg(url)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn();
    if started.is_err() {
        eprintln!("note: xdg-open is not installed: open {url} in a browser");
    }
}

/// Without the `ui` feature there is no view: the message says how to get it.
#[cfg(not(feature = "ui"))]
fn run(_: &Global, _: &Registry, _: engine::Workspace, _: Args) -> CmdResult {
    Err(CliError::Usage(
        "this pipeline was built without the browser view (cargo feature `ui`, on by \
         default); rebuild with `cargo install --path . --features ui`"
            .into(),
    ))
}

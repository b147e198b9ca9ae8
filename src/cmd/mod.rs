//! One module per subcommand; each exposes `Args` (clap) and `main(global, registry, args)
//! -> exit code`.

pub mod archive;
pub mod bench;
pub mod birl;
pub mod dag;
pub mod gc;
pub mod init;
pub mod inspect;
pub mod kinds;
pub mod pull;
pub mod push;
pub mod query;
pub mod remotes;
pub mod run;
pub mod show;
pub mod status;
pub mod verify;

use crate::Global;
use engine::error::EngineError;
use engine::plan::Plan;
use engine::{Registry, Workspace};

/// Prints an error for people and returns its exit code.
pub fn fail(e: &EngineError) -> u8 {
    eprintln!("error: {e}");
    e.exit_code() as u8
}

/// Loads the pipeline file named by the global flags, with the overrides.
pub fn load<'r>(g: &Global, reg: &'r Registry) -> Result<(Workspace, Plan<'r>), u8> {
    let file = g.pipeline_file();
    if g.file.is_none() && !file.exists() {
        eprintln!(
            "error: no pipeline.yaml in {} or any parent directory; `pipeline init` writes the \
             paper's pipeline and its datasets here, `-f FILE` names another pipeline file",
            file.parent().unwrap_or(std::path::Path::new(".")).display()
        );
        return Err(2);
    }
    let ws = Workspace::for_pipeline_file(&file);
    match engine::plan::load(&ws.pipeline_file, reg, &g.set) {
        Ok(plan) => Ok((ws, plan)),
        Err(e) => Err(fail(&EngineError::Pipeline(e))),
    }
}

/// Prints a serializable value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(v: &T) {
    match serde_json::to_string_pretty(v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("error: cannot encode JSON: {e}"),
    }
}

/// Default worker count: the machine's parallelism.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

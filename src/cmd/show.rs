//! `pipeline show STAGE[.OUTPUT] [--path]`: print an artifact recorded in the lock.

use super::{load_recorded as load, write_stdout_bytes};
use crate::Global;
use crate::error::{CmdResult, Outcome};
use engine::Registry;
use std::io::IsTerminal;

#[derive(clap::Args)]
pub struct Args {
    /// STAGE, STAGE.OUTPUT, or 'STAGE[k=v,...].OUTPUT' for one instance of a matrix stage.
    pub selector: String,
    /// Print the path of the artifact instead of its bytes.
    #[arg(long)]
    pub path: bool,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let (ws, plan) = load(g, reg)?;
    let t = engine::ops::show::find(&ws, &plan, &a.selector)?;
    let bytes = engine::ops::show::read(&ws, &t)?;
    // Not text: invalid UTF-8, or a NUL byte (valid UTF-8, but no text file has one).
    let binary = bytes.contains(&0) || std::str::from_utf8(&bytes).is_err();
    if a.path || (binary && std::io::stdout().is_terminal()) {
        let p = t.result_path.filter(|p| p.exists()).unwrap_or(t.path);
        println!("{}", p.display());
        if !a.path && !g.quiet {
            eprintln!(
                "({} is binary, {} bytes: path printed instead; redirect stdout to get the bytes)",
                t.file,
                bytes.len()
            );
        }
        return Ok(Outcome::Success);
    }
    write_stdout_bytes(&bytes)?;
    Ok(Outcome::Success)
}

//! `pipeline show STAGE[.OUTPUT] [--path]`: print an artifact recorded in the lock.

use super::{fail, load_recorded as load};
use crate::Global;
use engine::Registry;
use std::io::{IsTerminal, Write};

#[derive(clap::Args)]
pub struct Args {
    /// STAGE, STAGE.OUTPUT, or 'STAGE[k=v,...].OUTPUT' for one instance of a matrix stage.
    pub selector: String,
    /// Print the path of the artifact instead of its bytes.
    #[arg(long)]
    pub path: bool,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let (ws, plan) = match load(g, reg) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let t = match engine::ops::show::find(&ws, &plan, &a.selector) {
        Ok(t) => t,
        Err(e) => return fail(&e),
    };
    let bytes = match engine::ops::show::read(&ws, &t) {
        Ok(b) => b,
        Err(e) => return fail(&e),
    };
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
        return 0;
    }
    let mut out = std::io::stdout().lock();
    if out.write_all(&bytes).and_then(|_| out.flush()).is_err() {
        return 1;
    }
    0
}

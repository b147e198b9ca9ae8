//! `pipeline birl --mdp FILE.json --demos FILE.json [--json]`: Bayesian inverse
//! reinforcement learning (PolicyWalk, MAP reward) on any finite MDP. The file formats are
//! documented in `irl/README.md` and the top-level README.

use crate::Global;
use engine::Registry;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The MDP: `{"p": [action][state][next state], "gamma", "eta", "rmax", "delta", "steps", "seed", ...}`.
    #[arg(long, value_name = "FILE.json")]
    pub mdp: PathBuf,
    /// The demonstration: `[[state, action], ...]`.
    #[arg(long, value_name = "FILE.json")]
    pub demos: PathBuf,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> u8 {
    match irl::io::run_files(&a.mdp, &a.demos) {
        Ok(report) if g.json => {
            print!("{}", report.to_json());
            0
        }
        Ok(report) => {
            print!("{}", report.to_text());
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            2
        }
    }
}

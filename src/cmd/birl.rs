//! `pipeline birl --mdp FILE.json --demos FILE.json [--samples FILE.csv] [--json]`: Bayesian
//! inverse reinforcement learning (PolicyWalk) on any finite MDP: the MAP reward, its policy
//! and the posterior mean; with `--samples`, every reward the chain visited past burn-in as
//! CSV. The file formats are documented in `irl/README.md` and the top-level README.

use crate::Global;
use engine::Registry;
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The MDP: `{"p" (or "P"): [action][state][next state], "gamma", "eta", "rmax", "delta", "steps", "burn_in", "seed", ...}`.
    #[arg(long, value_name = "FILE.json")]
    pub mdp: PathBuf,
    /// The demonstration: `[[state, action], ...]`.
    #[arg(long, value_name = "FILE.json")]
    pub demos: PathBuf,
    /// Also write the chain's rewards after every proposal past burn-in to this CSV file
    /// (header `proposal,<state names>`; one row per proposal).
    #[arg(long, value_name = "FILE.csv")]
    pub samples: Option<PathBuf>,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> u8 {
    let (problem, demos) = match irl::io::load_files(&a.mdp, &a.demos) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    // Bounded before the chain starts: it shows no progress, and `--samples` keeps every step.
    let steps = problem.config.steps as u64;
    let n_states = problem.mdp.n_states() as f64;
    let limit = stages::limits::MAX_BIRL_STEPS;
    if steps > limit && !g.allow_large {
        let samples = if a.samples.is_some() {
            format!(
                ", and {} of samples in memory",
                engine::base::limits::bytes(steps as f64 * n_states * 8.0)
            )
        } else {
            String::new()
        };
        eprintln!(
            "error: {}: `steps` = {} is over the limit of {} (roughly {} of sampling on the recycling model's scale{samples}); {}",
            a.mdp.display(),
            engine::base::limits::grouped(steps),
            engine::base::limits::grouped(limit),
            engine::base::limits::duration(steps as f64 * stages::limits::SECS_PER_PROPOSAL),
            engine::base::limits::LIFT_HINT
        );
        return 2;
    }
    let (report, samples) = match irl::io::run_with_samples(&problem, &demos, a.samples.is_some()) {
        Ok(r) => r,
        Err(e @ irl::BirlError::NonFinite { .. }) => {
            eprintln!("error: {}: {e}", a.mdp.display());
            return 1;
        }
        Err(e) => {
            eprintln!("error: {}: {e}", a.mdp.display());
            return 2;
        }
    };
    if let Some(path) = &a.samples {
        let Some(samples) = samples else {
            eprintln!(
                "error: --samples {}: the chain has no proposal past burn-in ({} steps, burn-in {}); nothing written",
                path.display(),
                report.steps,
                report.burn_in
            );
            return 2;
        };
        let csv = irl::io::samples_csv(&samples, report.burn_in, report.state_names.as_deref());
        if let Err(e) = super::init::write_atomic(path, &csv) {
            eprintln!("error: --samples {}: cannot write: {e}", path.display());
            return 2;
        }
    }
    let text = if g.json {
        report.to_json()
    } else {
        report.to_text()
    };
    // A closed stdout (e.g. `| head`) is not an error of the computation.
    match std::io::stdout().write_all(text.as_bytes()) {
        Ok(()) => 0,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => 0,
        Err(e) => {
            eprintln!("error: writing the report: {e}");
            1
        }
    }
}

//! Plan-time checks of the stages' params: ranges (a discount in [0, 1), a rate in [0, 1],
//! a structure that is a DAG over the network's variables) and sizes that scale memory or
//! time, bounded with the estimated cost (see `engine::base::limits`; `--allow-large` lifts the
//! size limits, never the ranges). The defaults are 10 to 1,000 times what the paper's
//! pipeline asks for (README, Limits).

use engine::ParamError;
use engine::base::limits::{bytes, duration};
use engine::kind::check_size;

/// Trials simulated by one stage (the paper: 254 and 100).
pub const MAX_TRIALS: u64 = 1_000_000;
/// Structure-MCMC steps (the paper: 20,000).
pub const MAX_MCMC_STEPS: u64 = 10_000_000;
/// Clusters per perception (the paper: 2 or 3).
pub const MAX_CLUSTERS: u64 = 1_000;
/// PolicyWalk proposals per BIRL run (the paper: 3,000).
pub const MAX_BIRL_STEPS: u64 = 10_000_000;
/// BIRL runs (derived seeds) per stage (the paper: 20).
pub const MAX_SEEDS: u64 = 100_000;
/// Simulated demonstrations, rollouts or episodes per stage (the paper: 3,000 and 1,000).
pub const MAX_REPETITIONS: u64 = 10_000_000;

/// Bytes of one simulated trial while it is held and written as CSV (a lower bound).
const TRIAL_BYTES: f64 = (std::mem::size_of::<robotworld::Trial>() + 64) as f64;
/// Seconds per PolicyWalk proposal on a model of the recycling task's size (17 states, 6
/// actions), a rough figure from `pipeline birl` on one core (1,000,000 proposals took 2.1 s
/// of CPU time; README, Limits).
pub const SECS_PER_PROPOSAL: f64 = 2e-6;
/// Seconds per structure-MCMC step on the affordance network's 254 trials (rough, one core:
/// 2,000,000 steps took 2.2 s of CPU time).
const SECS_PER_MCMC_STEP: f64 = 1e-6;

/// `trials` at `path`.
pub fn trials(errors: &mut Vec<ParamError>, path: &str, n: usize) {
    check_size(errors, path, n as u64, MAX_TRIALS, |n| {
        format!("at least {} of trials in memory", bytes(n * TRIAL_BYTES))
    });
}

/// Structure MCMC: `steps` (its score trace keeps 8 bytes per kept step) and `thin`.
pub fn mcmc(errors: &mut Vec<ParamError>, steps: usize, thin: usize) {
    if thin == 0 {
        errors.push(ParamError::new("mcmc.thin", "0: expected at least 1"));
    }
    check_size(errors, "mcmc.steps", steps as u64, MAX_MCMC_STEPS, |n| {
        format!(
            "a score trace of {} and roughly {} of sampling",
            bytes(n * 8.0 / thin.max(1) as f64),
            duration(n * SECS_PER_MCMC_STEP)
        )
    });
}

/// One perception's cluster count `k` at `path`.
pub fn clusters(errors: &mut Vec<ParamError>, path: &str, k: usize) {
    if k == 0 {
        errors.push(ParamError::new(path, "0: expected at least 1 cluster"));
    }
    check_size(errors, path, k as u64, MAX_CLUSTERS, |k| {
        format!(
            "exact 1-D k-means keeps a k x trials table: {} per 1,000 trials",
            bytes(k * 1_001.0 * 16.0)
        )
    });
}

/// The BIRL settings every learning stage shares, `runs` BIRL runs of `steps` proposals.
pub fn birl(
    errors: &mut Vec<ParamError>,
    b: &crate::task::common::BirlSettings,
    runs: u64,
    runs_path: Option<&str>,
) {
    if let Err(e) = irl::check_gamma(b.gamma) {
        errors.push(ParamError::new("gamma", e.to_string()));
    }
    for p in b.config().problems() {
        match p {
            irl::BirlError::Config {
                field,
                value,
                expected,
            } => errors.push(ParamError::new(field, format!("{value}: {expected}"))),
            other => errors.push(ParamError::new("", other.to_string())),
        }
    }
    check_size(errors, "steps", b.steps as u64, MAX_BIRL_STEPS, |n| {
        format!(
            "roughly {} of sampling per BIRL run, {} runs",
            duration(n * SECS_PER_PROPOSAL),
            runs
        )
    });
    if let Some(path) = runs_path {
        check_size(errors, path, runs, MAX_SEEDS, |n| {
            format!(
                "roughly {} of sampling",
                duration(n * b.steps as f64 * SECS_PER_PROPOSAL)
            )
        });
    }
}

/// A repetition count (demonstrations, rollouts, episodes) at `path`.
pub fn repetitions(errors: &mut Vec<ParamError>, path: &str, n: usize, what: &str) {
    check_size(errors, path, n as u64, MAX_REPETITIONS, |n| {
        format!("{n:.0} {what}")
    });
}

/// A probability at `path`: a number in [0, 1].
pub fn probability(errors: &mut Vec<ParamError>, path: &str, x: f64) {
    if !(0.0..=1.0).contains(&x) {
        errors.push(ParamError::new(
            path,
            format!("{x}: expected a probability in [0, 1]"),
        ));
    }
}

/// A positive finite number at `path`.
pub fn positive(errors: &mut Vec<ParamError>, path: &str, x: f64) {
    if !(x.is_finite() && x > 0.0) {
        errors.push(ParamError::new(
            path,
            format!("{x}: expected a finite number > 0"),
        ));
    }
}

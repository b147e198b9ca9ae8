//! `pipeline learn --data FILE.csv [--method hc|tabu|mcmc] [--score bdeu|bic|k2] [--seed N]
//! -o FILE.bif [--force]`: structure learning on the user's own data with the `bayesnet`
//! library (the same code as the `learn_affordances` stage), the learned structure's
//! parameters fitted (Dirichlet posterior mean, BDeu ESS 1), written as BIF.
//!
//! The data file is CSV (or TSV) with a header of variable names; every other line is one
//! observation of discrete state names. The states of a variable are the values in its
//! column, sorted.

use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use bayesnet::{
    Dataset, HillClimbConfig, McmcConfig, Network, Prior, ReadOptions, Score, hill_climb, mcmc,
};
use engine::Registry;
use rand::SeedableRng;
use std::path::{Path, PathBuf};

/// The search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Greedy hill climbing: the best single-arc change until none improves the score.
    Hc,
    /// Tabu search (bnlearn's defaults: a tabu list of 10, up to 10 steps without
    /// improvement).
    Tabu,
    /// Structure MCMC; the highest-scoring graph visited is written.
    Mcmc,
}

/// The score the search maximises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScoreArg {
    /// BDeu log marginal likelihood (equivalent sample size: --ess).
    Bdeu,
    /// Log likelihood minus 0.5 ln(N) per free parameter.
    Bic,
    /// Cooper-Herskovits log marginal likelihood (all pseudo-counts 1).
    K2,
}

#[derive(clap::Args)]
pub struct Args {
    /// The data: CSV (or TSV) with a header of variable names, one observation a line of
    /// discrete state names.
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// The structure search.
    #[arg(long, value_enum, default_value = "tabu")]
    pub method: Method,
    /// The score.
    #[arg(long, value_enum, default_value = "bdeu")]
    pub score: ScoreArg,
    /// Equivalent sample size of BDeu (the score and the parameters).
    #[arg(long, default_value_t = 1.0)]
    pub ess: f64,
    /// Rounds of iterated local search after the climb (hc and tabu): kicks of the best
    /// graph, climbing again after each, while one improves it.
    #[arg(long, default_value_t = 0)]
    pub kicks: usize,
    /// Seed of the MCMC chain (hc and tabu are deterministic and ignore it).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// MCMC steps after burn-in.
    #[arg(long, default_value_t = 20_000)]
    pub steps: usize,
    /// MCMC burn-in steps.
    #[arg(long, default_value_t = 2_000)]
    pub burn_in: usize,
    /// The BIF file to write.
    #[arg(short = 'o', long = "output", value_name = "FILE.bif")]
    pub output: PathBuf,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
}

/// Every error of `learn` is one of its input (the data, the flags, the output path): exit 2.
pub fn main(g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    run(g, &a)?;
    Ok(Outcome::Success)
}

/// `CONTEXT: ERROR: ITS SOURCE: ...`, the whole chain of causes after what was being done.
fn context(what: impl std::fmt::Display, e: &dyn std::error::Error) -> CliError {
    let mut message = format!("{what}: {e}");
    let mut source = e.source();
    while let Some(s) = source {
        // An error that prints its cause already (`file: No such file ...`) is not repeated.
        let text = s.to_string();
        if !message.contains(&text) {
            message.push_str(&format!(": {text}"));
        }
        source = s.source();
    }
    CliError::Usage(message)
}

/// What was learned, as printed (and, with --json, as JSON).
#[derive(serde::Serialize)]
struct Summary {
    data: String,
    rows: usize,
    variables: usize,
    method: &'static str,
    score: &'static str,
    score_value: f64,
    arcs: Vec<(String, String)>,
    output: String,
}

fn run(g: &Global, a: &Args) -> Result<(), CliError> {
    if a.output.exists() && !a.force {
        return Err(CliError::usage(format!(
            "-o {}: the file exists; give --force to replace it, or another path",
            a.output.display()
        )));
    }
    if a.output.is_dir() {
        return Err(CliError::usage(format!(
            "-o {}: is a directory; give a file path",
            a.output.display()
        )));
    }
    let score = match a.score {
        ScoreArg::Bdeu => Score::Bdeu { ess: a.ess },
        ScoreArg::Bic => Score::Bic,
        ScoreArg::K2 => Score::K2,
    };
    score
        .validate()
        .map_err(|e| context(format!("--ess {}", a.ess), &e))?;
    let data = Dataset::from_path(&a.data, &ReadOptions::default())
        .map_err(|e| context(format!("--data {}", a.data.display()), &e))?;
    if data.n_rows() == 0 {
        return Err(CliError::usage(format!(
            "--data {}: no observations after the header; learning needs at least one row",
            a.data.display()
        )));
    }
    let (dag, score_value) = match a.method {
        Method::Hc | Method::Tabu => {
            let tabu = a.method == Method::Tabu;
            let config = HillClimbConfig {
                score,
                tabu_length: if tabu { 10 } else { 0 },
                max_tabu_steps: if tabu { 10 } else { 0 },
                kick_rounds: a.kicks,
                ..HillClimbConfig::default()
            };
            let r = hill_climb(&data, &config)
                .map_err(|e| context(format!("structure search on {}", a.data.display()), &e))?;
            (r.dag, r.score)
        }
        Method::Mcmc => {
            if a.steps == 0 {
                return Err(CliError::usage(
                    "--steps 0: the chain needs at least one step",
                ));
            }
            let config = McmcConfig {
                score,
                steps: a.steps,
                burn_in: a.burn_in,
                top_dags: 1,
                ..McmcConfig::default()
            };
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a.seed);
            let r = mcmc(&data, &config, &mut rng)
                .map_err(|e| context(format!("structure MCMC on {}", a.data.display()), &e))?;
            (r.map_dag, r.map_score)
        }
    };
    let prior = Prior::Bdeu {
        ess: if a.score == ScoreArg::Bdeu {
            a.ess
        } else {
            1.0
        },
    };
    let net =
        Network::fit(&dag, &data, prior).map_err(|e| context("fitting the parameters", &e))?;
    let name = a
        .data
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("learned");
    let bif =
        bayesnet::bif::write_bif(&net, &bif_name(name)).map_err(|e| context("writing BIF", &e))?;
    write_new(&a.output, &bif, a.force)?;
    let summary = Summary {
        data: a.data.display().to_string(),
        rows: data.n_rows(),
        variables: data.n_vars(),
        method: match a.method {
            Method::Hc => "hc",
            Method::Tabu => "tabu",
            Method::Mcmc => "mcmc",
        },
        score: match a.score {
            ScoreArg::Bdeu => "bdeu",
            ScoreArg::Bic => "bic",
            ScoreArg::K2 => "k2",
        },
        score_value,
        arcs: dag.to_named_arcs(data.variables()),
        output: a.output.display().to_string(),
    };
    if g.json {
        super::print_json(&summary);
    } else {
        let arcs: Vec<String> = summary
            .arcs
            .iter()
            .map(|(f, t)| format!("{f} -> {t}"))
            .collect();
        let text = format!(
            "{} rows, {} variables; {} with {}: score {:.4}, {} arcs\n{}{}wrote {}\n",
            summary.rows,
            summary.variables,
            summary.method,
            summary.score,
            summary.score_value,
            arcs.len(),
            arcs.join("\n"),
            if arcs.is_empty() { "" } else { "\n" },
            summary.output
        );
        let _ = super::write_stdout(&text);
    }
    Ok(())
}

/// A BIF network name from a file stem: letters, digits and `_` only.
fn bif_name(stem: &str) -> String {
    let s: String = stem
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        format!("net_{s}")
    } else {
        s
    }
}

/// Writes atomically (temp file beside it, then rename; mode from the umask), refusing to
/// replace an existing file unless `force`.
fn write_new(path: &Path, text: &str, force: bool) -> Result<(), CliError> {
    if !force && path.exists() {
        return Err(CliError::usage(format!(
            "-o {}: the file exists; give --force to replace it",
            path.display()
        )));
    }
    super::init::write_atomic(path, text).map_err(|e| context(format!("-o {}", path.display()), &e))
}

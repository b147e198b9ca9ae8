//! `pipeline query --network NET --target VAR [--evidence VAR=state,...] [--json]`: exact
//! inference on a Bayesian network, from a BIF or JSON file or from a network artifact of the
//! pipeline (`STAGE.OUTPUT`, e.g. `affordances.network`, resolved through the lock).
//! `pipeline query --network NET --batch FILE.json` answers many queries in one process,
//! one JSON line each (`{"target", "states", "probabilities", "log_evidence"}`), in the
//! file's order; the file is a JSON array of `{"target": "VAR", "evidence": {"VAR": "state"}}`.

use super::{fail, load};
use crate::Global;
use engine::Registry;
use std::path::Path;

#[derive(clap::Args)]
pub struct Args {
    /// A network file (`.bif` or `.json`), or a pipeline artifact `STAGE.OUTPUT`.
    #[arg(long, value_name = "FILE|STAGE.OUTPUT")]
    pub network: String,
    /// The variable whose posterior is printed.
    #[arg(long, value_name = "VAR", required_unless_present = "batch")]
    pub target: Option<String>,
    /// Hard evidence, e.g. `Action=grasp,Shape=circle`.
    #[arg(
        long,
        value_name = "VAR=state,...",
        default_value = "",
        conflicts_with = "batch"
    )]
    pub evidence: String,
    /// A JSON array of queries `{"target": "VAR", "evidence": {"VAR": "state", ...}}`;
    /// prints one JSON line per query, in order.
    #[arg(long, value_name = "FILE.json", conflicts_with = "target")]
    pub batch: Option<std::path::PathBuf>,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let net = match load_network(g, reg, &a.network) {
        Ok(n) => n,
        Err(code) => return code,
    };
    if let Some(batch) = &a.batch {
        return run_batch(&net, &a.network, batch);
    }
    let target = a.target.as_deref().unwrap_or_default();
    match bayesnet::query_report_from_text(&net, target, &a.evidence) {
        Ok(report) if g.json => {
            println!("{}", report.to_json());
            0
        }
        Ok(report) => {
            print!("{}", report.to_text());
            0
        }
        Err(e) => {
            eprintln!("error: {}: {e}", a.network);
            2
        }
    }
}

/// Answers every query of the batch file, one JSON line each, on stdout.
fn run_batch(net: &bayesnet::Network, network: &str, batch: &Path) -> u8 {
    use std::io::Write;
    let text = match std::fs::read_to_string(batch) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: --batch {}: {e}", batch.display());
            return 2;
        }
    };
    let queries = match bayesnet::parse_batch(net, &text, &batch.display().to_string()) {
        Ok(q) => q,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let engine = bayesnet::PrunedInference::new(net);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (i, q) in queries.iter().enumerate() {
        match bayesnet::report_pruned(&engine, q.target, &q.evidence) {
            Ok(r) => {
                if writeln!(out, "{}", r.to_json()).is_err() {
                    return 1;
                }
            }
            Err(e) => {
                let _ = out.flush();
                eprintln!("error: {}: query {i} on {network}: {e}", batch.display());
                return 2;
            }
        }
    }
    if out.flush().is_err() {
        return 1;
    }
    0
}

/// Reads the network from a file, or from the artifact the lock records for `STAGE.OUTPUT`.
fn load_network(g: &Global, reg: &Registry, source: &str) -> Result<bayesnet::Network, u8> {
    let path = Path::new(source);
    if path.is_file() {
        return bayesnet::Network::from_path(path).map_err(|e| {
            eprintln!("error: {source}: {e}");
            2
        });
    }
    if path.is_dir() {
        eprintln!(
            "error: --network {source}: is a directory, not a network file (give a .bif or .json file, or a pipeline artifact STAGE.OUTPUT such as affordances.network)"
        );
        return Err(2);
    }
    let looks_like_artifact = !source.contains('/') && source.contains('.');
    if !looks_like_artifact {
        eprintln!(
            "error: --network {source}: no such file (give a .bif or .json file, or a pipeline \
             artifact STAGE.OUTPUT such as affordances.network)"
        );
        return Err(2);
    }
    let (ws, plan) = load(g, reg)?;
    let target = engine::ops::show::find(&ws, &plan, source).map_err(|e| fail(&e))?;
    let bytes = engine::ops::show::read(&ws, &target).map_err(|e| fail(&e))?;
    let text = String::from_utf8(bytes).map_err(|_| {
        eprintln!("error: {source}: the artifact is not text, so not a network");
        2
    })?;
    let parsed = if target.file.ends_with(".bif") {
        bayesnet::Network::from_bif(&text)
    } else {
        bayesnet::Network::from_json(&text)
    };
    parsed.map_err(|e| {
        eprintln!("error: {source} ({}): {e}", target.file);
        2
    })
}

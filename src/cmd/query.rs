//! `pipeline query --network NET --target VAR [--evidence VAR=state,...] [--json]`: exact
//! inference on a Bayesian network, from a BIF or JSON file or from a network artifact of the
//! pipeline (`STAGE.OUTPUT`, e.g. `affordances.network`, resolved through the lock).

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
    #[arg(long, value_name = "VAR")]
    pub target: String,
    /// Hard evidence, e.g. `Action=grasp,Shape=circle`.
    #[arg(long, value_name = "VAR=state,...", default_value = "")]
    pub evidence: String,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let net = match load_network(g, reg, &a.network) {
        Ok(n) => n,
        Err(code) => return code,
    };
    match bayesnet::query_report_from_text(&net, &a.target, &a.evidence) {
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
    let target = engine::show::find(&ws, &plan, source).map_err(|e| fail(&e))?;
    let bytes = engine::show::read(&ws, &target).map_err(|e| fail(&e))?;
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

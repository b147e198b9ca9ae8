//! `pipeline query --network NET --target VAR [--evidence VAR=state,...] [--json]`: exact
//! inference on a Bayesian network, from a BIF or JSON file or from a network artifact of the
//! pipeline (`STAGE.OUTPUT`, e.g. `affordances.network`, resolved through the lock).
//! `pipeline query --network NET --batch FILE.json` answers many queries in one process,
//! one JSON line each (`{"target", "states", "probabilities", "log_evidence"}`), in the
//! file's order; the file is a JSON array of `{"target": "VAR", "evidence": {"VAR": "state"}}`.

use super::load;
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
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

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let start = Stamp::now();
    let net = load_network(g, reg, &a.network)?;
    if let Some(batch) = &a.batch {
        let loaded = Stamp::now();
        let outcome = run_batch(&net, &a.network, batch)?;
        if engine::base::timing::enabled() {
            // For bench/vs_pyagrum.py: the process's own time, without start-up and exit.
            eprintln!("timing: query load {}", loaded.since(&start));
            eprintln!("timing: query answers {}", Stamp::now().since(&loaded));
        }
        return Ok(outcome);
    }
    let target = a.target.as_deref().unwrap_or_default();
    let report = bayesnet::query_report_from_text(&net, target, &a.evidence)
        .map_err(|e| CliError::usage(format!("{}: {e}", a.network)))?;
    if g.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.to_text());
    }
    Ok(Outcome::Success)
}

/// Wall clock and CPU time of the process (user + system, `CLOCK_PROCESS_CPUTIME_ID`).
struct Stamp {
    wall: std::time::Instant,
    cpu: f64,
}

impl Stamp {
    fn now() -> Self {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime(2) fills the struct it is given.
        let cpu = if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) } == 0 {
            t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
        } else {
            f64::NAN
        };
        Stamp {
            wall: std::time::Instant::now(),
            cpu,
        }
    }

    /// `W ms wall, C ms cpu` since `earlier`.
    fn since(&self, earlier: &Stamp) -> String {
        format!(
            "{:.3} ms wall, {:.3} ms cpu",
            (self.wall - earlier.wall).as_secs_f64() * 1e3,
            (self.cpu - earlier.cpu) * 1e3
        )
    }
}

/// Answers every query of the batch file, one JSON line each, on stdout.
fn run_batch(net: &bayesnet::Network, network: &str, batch: &Path) -> CmdResult {
    use std::io::Write;
    let text = std::fs::read_to_string(batch)
        .map_err(|e| CliError::usage(format!("--batch {}: {e}", batch.display())))?;
    let queries = bayesnet::parse_batch(net, &text, &batch.display().to_string())
        .map_err(|e| CliError::usage(e.to_string()))?;
    let engine = bayesnet::PrunedInference::new(net);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (i, q) in queries.iter().enumerate() {
        let r = bayesnet::report_pruned(&engine, q.target, &q.evidence).map_err(|e| {
            let _ = out.flush();
            CliError::usage(format!("{}: query {i} on {network}: {e}", batch.display()))
        })?;
        writeln!(out, "{}", r.to_json()).map_err(CliError::Stdout)?;
    }
    out.flush().map_err(CliError::Stdout)?;
    Ok(Outcome::Success)
}

/// Reads the network from a file, or from the artifact the lock records for `STAGE.OUTPUT`.
fn load_network(g: &Global, reg: &Registry, source: &str) -> Result<bayesnet::Network, CliError> {
    let path = Path::new(source);
    if path.is_file() {
        return bayesnet::Network::from_path(path)
            .map_err(|e| CliError::usage(format!("{source}: {e}")));
    }
    if path.is_dir() {
        return Err(CliError::usage(format!(
            "--network {source}: is a directory, not a network file (give a .bif or .json file, or a pipeline artifact STAGE.OUTPUT such as affordances.network)"
        )));
    }
    let looks_like_artifact = !source.contains('/') && source.contains('.');
    if !looks_like_artifact {
        return Err(CliError::usage(format!(
            "--network {source}: no such file (give a .bif or .json file, or a pipeline \
             artifact STAGE.OUTPUT such as affordances.network)"
        )));
    }
    let (ws, plan) = load(g, reg)?;
    let stage = source.split(['.', '[']).next().unwrap_or(source);
    if plan.stage_index(stage).is_none() {
        // `nope.bif` reads as STAGE.OUTPUT too, but a missing file is the likelier mistake.
        return Err(CliError::usage(format!(
            "--network {source}: no such file, and no stage `{stage}` for a pipeline \
             artifact STAGE.OUTPUT (give a .bif or .json file, or an artifact such as \
             affordances.network)"
        )));
    }
    let target = engine::ops::show::find(&ws, &plan, source)?;
    let bytes = engine::ops::show::read(&ws, &target)?;
    let text = String::from_utf8(bytes).map_err(|_| {
        CliError::usage(format!(
            "{source}: the artifact is not text, so not a network"
        ))
    })?;
    let parsed = if target.file.ends_with(".bif") {
        bayesnet::Network::from_bif(&text)
    } else {
        bayesnet::Network::from_json(&text)
    };
    parsed.map_err(|e| CliError::usage(format!("{source} ({}): {e}", target.file)))
}

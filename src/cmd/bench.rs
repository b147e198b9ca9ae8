//! `pipeline bench-engine`: measures the engine's overhead on generated pipelines of trivial
//! `command` stages in temp dirs, and the same shapes, running the same shell commands, in
//! the peers that are installed here: GNU make (an mtime-only floor), Snakemake and DVC,
//! interleaved run by run. Every figure is measured in this run; a peer that is not on PATH
//! is reported as "not installed", never given a number.
//!
//! Every figure is a whole process (start-up included). The machine may be shared and
//! noisy: read ratios and CPU times, not single wall times. `--write-docs FILE` also
//! rewrites the bench's section of the speed page. The measuring is `crate::bench`, the
//! tables `crate::bench::report`; this module parses the flags and prints.

use crate::Global;
use crate::bench::report::{Header, PEER_NOTES, replace_section, shape_table, utc_minutes};
use crate::bench::shapes::{fan_out, six_stages};
use crate::bench::{Peer, Runs, Tool, bench_shape, tools_at_size, write_project};
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Repetitions per scenario (pipeline and make).
    #[arg(long, default_value_t = 7)]
    pub runs: usize,
    /// Repetitions per scenario for Snakemake and DVC (they take seconds per run).
    #[arg(long, default_value_t = 3)]
    pub peer_runs: usize,
    /// Matrix size of the large sweep (pipeline and make; 0: not measured).
    #[arg(long, default_value_t = 1200)]
    pub sweep: usize,
    /// Peers to measure beside pipeline (those not installed are reported as such).
    #[arg(long, value_delimiter = ',', default_value = "make,snakemake,dvc")]
    pub peers: Vec<Peer>,
    /// Also replace the bench's section of this Markdown file (between its
    /// `<!-- bench-engine: begin ... -->` and `<!-- bench-engine: end -->` lines) with the
    /// tables, e.g. docs/speed.md.
    #[arg(long, value_name = "FILE")]
    pub write_docs: Option<PathBuf>,
    /// Only write the 6- and 200-stage shapes into DIR (`DIR/6/pipeline`, `DIR/6/make`,
    /// `DIR/200/…`: the pipeline file, and the Makefile with its `late_k.txt`) and stop:
    /// workspaces to time by hand, e.g. with `examples/bench-cpu.py`.
    #[arg(long, value_name = "DIR", conflicts_with = "write_docs")]
    pub write_shapes: Option<PathBuf>,
}

/// `--write-shapes DIR`: the measured shapes' pipeline and make projects, nothing timed.
fn write_shapes(dir: &std::path::Path) -> CmdResult {
    for (name, shape) in [("6", six_stages()), ("200", fan_out(198))] {
        write_project(
            &dir.join(name).join("pipeline"),
            &Tool::Pipeline(PathBuf::new()),
            &shape,
        )
        .map_err(CliError::Failed)?;
        write_project(
            &dir.join(name).join("make"),
            &Tool::Peer(Peer::Make),
            &shape,
        )
        .map_err(CliError::Failed)?;
    }
    println!("wrote the 6- and 200-stage shapes under {}", dir.display());
    Ok(Outcome::Success)
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split(' ').next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into())
}

pub fn main(_g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    if let Some(dir) = &a.write_shapes {
        return write_shapes(dir);
    }
    let exe = std::env::current_exe()
        .map_err(|e| CliError::failed(format!("cannot find the pipeline binary: {e}")))?;
    let runs = Runs {
        fast: a.runs.max(1),
        slow: a.peer_runs.max(1),
    };
    // Refuse a bad target before minutes of measuring.
    let page = match &a.write_docs {
        Some(f) => {
            let text = std::fs::read_to_string(f)
                .map_err(|e| CliError::failed(format!("cannot read {}: {e}", f.display())))?;
            replace_section(&text, "")
                .map_err(|e| CliError::failed(format!("{}: {e}", f.display())))?;
            Some((f, text))
        }
        None => None,
    };
    let mut tools = vec![Tool::Pipeline(exe)];
    let (mut installed, mut missing, mut lines) = (Vec::new(), Vec::new(), Vec::new());
    for p in &a.peers {
        if installed.contains(p) || missing.contains(&p.title()) {
            continue;
        }
        match p.version() {
            Some(v) => {
                lines.push(format!("{}: {v}", p.title()));
                installed.push(*p);
                tools.push(Tool::Peer(*p));
            }
            None => {
                lines.push(format!(
                    "{}: not installed (`{}` is not on PATH)",
                    p.title(),
                    p.program()
                ));
                missing.push(p.title());
            }
        }
    }
    let started = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let load_before = load();
    let mut shapes = vec![six_stages(), fan_out(198)];
    if a.sweep > 0 {
        shapes.push(fan_out(a.sweep));
    }
    let mut tables = String::new();
    for (i, shape) in shapes.iter().enumerate() {
        let (measured, mut absent) = tools_at_size(&tools, i == 2);
        absent.extend(missing.iter().map(|m| (*m, "not installed")));
        let subjects = bench_shape(&measured, shape, runs).map_err(CliError::Failed)?;
        let t = shape_table(shape, &subjects, &absent);
        println!("{t}");
        tables += &t;
        tables += "\n";
    }
    let header = Header {
        started: utc_minutes(started),
        load_before,
        load_after: load(),
        runs,
        command: std::iter::once("pipeline".to_string())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" "),
        peers: lines,
    };
    println!("{}\n{PEER_NOTES}", header.render());
    if let Some((f, text)) = page {
        let section = format!("{}\n{tables}{PEER_NOTES}", header.render());
        let new = replace_section(&text, &section).map_err(CliError::Failed)?;
        engine::base::atomic::write_beside(f, new.as_bytes())
            .map_err(|e| CliError::failed(e.to_string()))?;
        println!("wrote the bench-engine section of {}", f.display());
    }
    Ok(Outcome::Success)
}

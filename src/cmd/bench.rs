//! `pipeline bench-engine`: measures the engine's overhead on generated pipelines of trivial
//! stages in temp dirs, and the same shapes in the peers that are installed here: GNU make
//! (an mtime-only floor), Snakemake and DVC. Every figure is measured in this run; a peer
//! that is not on PATH is reported as "not installed", never given a number.
//!
//! Every figure is the wall time of a whole process (start-up included). The machine may be
//! shared and noisy: read ranges, not single numbers. The measuring is `crate::bench`; this
//! module parses the flags and prints the tables.

use crate::Global;
use crate::bench::shapes::{Shape, fan_out, six_stages};
use crate::bench::{FORCE, NOOP, Peer, Rows, bench_peer, bench_pipeline, median, summary};
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;

#[derive(clap::Args)]
pub struct Args {
    /// Repetitions per scenario (pipeline).
    #[arg(long, default_value_t = 7)]
    pub runs: usize,
    /// Repetitions per scenario for the peers (Snakemake and DVC take seconds per run).
    #[arg(long, default_value_t = 3)]
    pub peer_runs: usize,
    /// Matrix size of the large sweep (pipeline only).
    #[arg(long, default_value_t = 1200)]
    pub sweep: usize,
    /// Peers to measure beside pipeline (those not installed are reported as such).
    #[arg(long, value_delimiter = ',', default_value = "make,snakemake,dvc")]
    pub peers: Vec<Peer>,
}

pub fn main(_g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    let exe = std::env::current_exe()
        .map_err(|e| CliError::failed(format!("cannot find the pipeline binary: {e}")))?;
    let runs = a.runs.max(1);
    let peer_runs = a.peer_runs.max(1);
    let mut peers: Vec<(Peer, Option<String>)> = Vec::new();
    for p in &a.peers {
        if !peers.iter().any(|(q, _)| q == p) {
            peers.push((*p, p.version()));
        }
    }
    print_header(runs, peer_runs, &peers);
    let shapes = [
        (six_stages(), true),
        (fan_out(198), true),
        (fan_out(a.sweep), false),
    ];
    for (shape, with_peers) in &shapes {
        let (rows, per_stage) = bench_pipeline(&exe, shape, runs).map_err(CliError::Failed)?;
        let mut columns: Vec<(String, Option<Rows>)> = Vec::new();
        if *with_peers {
            for (p, v) in &peers {
                let measured = match v {
                    None => None,
                    Some(_) => Some(
                        bench_peer(*p, shape, peer_runs)
                            .map_err(|e| CliError::failed(format!("{}: {e}", p.title())))?,
                    ),
                };
                columns.push((p.title().to_string(), measured));
            }
        }
        print_shape(shape, &rows, per_stage, &columns);
    }
    println!(
        "make is an mtime-only floor: its status is `make -q`, and reverting a param rebuilds. \
         Snakemake: `--cores 1`, status `--dry-run`, the param through `--config`. DVC: \
         `init --no-scm`, `repro -q`, status `status -q`, the param in params.yaml."
    );
    Ok(Outcome::Success)
}

/// What is measured, on what load, and which peers are installed.
fn print_header(runs: usize, peer_runs: usize, peers: &[(Peer, Option<String>)]) {
    println!(
        "pipeline bench-engine: wall ms per process, median (min–max) of {runs} runs for pipeline \
         and {peer_runs} for the peers, all measured now on this machine (load {}); trivial stages\n",
        std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|l| l.split(' ').next().map(str::to_string))
            .unwrap_or_else(|| "unknown".into())
    );
    for (p, v) in peers {
        match v {
            Some(v) => println!("- {}: {v}", p.title()),
            None => println!(
                "- {}: not installed (`{}` is not on PATH)",
                p.title(),
                p.program()
            ),
        }
    }
    println!();
}

/// One shape's table (a column per peer) and its per-stage overheads.
fn print_shape(shape: &Shape, rows: &Rows, per_stage: f64, columns: &[(String, Option<Rows>)]) {
    println!("## {}\n", shape.title);
    let mut head = String::from("| scenario | pipeline (ms) |");
    let mut rule = String::from("|---|---|");
    for (t, _) in columns {
        head += &format!(" {t} (ms) |");
        rule += "---|";
    }
    println!("{head}\n{rule}");
    for (scenario, ms) in rows {
        let mut line = format!("| {scenario} | {} |", summary(ms));
        for (_, col) in columns {
            let cell = match col {
                None => "not installed".to_string(),
                Some(r) => r
                    .iter()
                    .find(|x| x.0 == *scenario)
                    .map(|x| summary(&x.1))
                    .unwrap_or_else(|| "–".into()),
            };
            line += &format!(" {cell} |");
        }
        println!("{line}");
    }
    println!(
        "\noverhead per executed trivial stage (forced -j1 run minus the planned no-op, per stage): pipeline {:.3} ms{}\n",
        per_stage,
        columns
            .iter()
            .filter_map(|(t, c)| {
                let r = c.as_ref()?;
                let f = median(&r.iter().find(|x| x.0 == FORCE)?.1);
                let n = median(&r.iter().find(|x| x.0 == NOOP)?.1);
                Some(format!(
                    "; {t} {:.3} ms",
                    (f - n) / shape.stages.len() as f64
                ))
            })
            .collect::<String>()
    );
}

//! `pipeline bench-engine`: measures the engine's overhead on generated pipelines of trivial
//! stages in a temp dir (the same shapes as the DVC/Snakemake/make measurements in the
//! project's research notes) and prints the figures beside the peers'.
//!
//! Every figure is the wall time of a whole `pipeline` process (start-up included), as the
//! peers were measured. The machine is shared and noisy: read ranges, not single numbers.

use crate::Global;
use engine::Registry;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

#[derive(clap::Args)]
pub struct Args {
    /// Repetitions per scenario.
    #[arg(long, default_value_t = 7)]
    pub runs: usize,
    /// Matrix size of the large sweep.
    #[arg(long, default_value_t = 1200)]
    pub sweep: usize,
}

/// prep → clean → feat → {model_a, model_b} → eval; `late_k` is read by model_b and eval.
fn six_stages() -> String {
    let s = |name: &str, tag: &str, after: &str| {
        let inputs = if after.is_empty() {
            String::new()
        } else {
            format!("    inputs: {{after: {after}}}\n")
        };
        format!("  {name}:\n    uses: sleep\n    params: {{ms: 0, tag: {tag}}}\n{inputs}")
    };
    let mut p = String::from("version: 1\nseed: 1\nparams:\n  late_k: 1\nstages:\n");
    p += &s("prep", "prep", "");
    p += &s("clean", "clean", "prep.done");
    p += &s("feat", "feat", "clean.done");
    p += &s("model_a", "a", "feat.done");
    p += &s("model_b", "\"${params.late_k}\"", "feat.done");
    // `after` is a `many` input, so a list would need two sources; eval follows model_a and
    // reads late_k itself, so exactly two stages (model_b, eval) depend on the late param.
    p += "  eval:\n    uses: sleep\n    params: {ms: 0, tag: \"${params.late_k}\"}\n    inputs: {after: model_a.done}\n";
    p
}

/// prep → N-instance matrix → agg; `late_k` is read by agg only.
fn sweep(n: usize) -> String {
    format!(
        "version: 1\nseed: 1\nparams:\n  late_k: 1\nstages:\n  prep:\n    uses: sleep\n    params: {{ms: 0, tag: prep}}\n  sweep:\n    uses: sleep\n    matrix: {{trial: {{range: [0, {n}]}}}}\n    params: {{ms: 0, tag: \"${{matrix.trial}}\"}}\n    inputs: {{after: prep.done}}\n  agg:\n    uses: sleep\n    params: {{ms: 0, tag: \"${{params.late_k}}\"}}\n    inputs: {{after: sweep.done}}\n"
    )
}

fn time(exe: &Path, dir: &Path, args: &[&str]) -> Result<f64, String> {
    let t = Instant::now();
    let out = Command::new(exe)
        .current_dir(dir)
        .args(args)
        .output()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    let ms = t.elapsed().as_secs_f64() * 1000.0;
    if !out.status.success() {
        return Err(format!(
            "`pipeline {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(ms)
}

/// (scenario, make, Snakemake, DVC) medians in ms from the research notes.
type PeerRow = (&'static str, &'static str, &'static str, &'static str);

struct Row {
    scenario: &'static str,
    ms: Vec<f64>,
}

fn summary(ms: &[f64]) -> String {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    let med = v[v.len() / 2];
    format!("{med:.1} ({:.1}–{:.1})", v[0], v[v.len() - 1])
}

fn bench(exe: &Path, pipeline: &str, runs: usize, late: bool) -> Result<(Vec<Row>, f64), String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    std::fs::write(dir.path().join("pipeline.yaml"), pipeline).map_err(|e| e.to_string())?;
    let d = dir.path();
    let mut rows = Vec::new();
    let full = time(exe, d, &["-q", "run", "-j", "1"])?;
    rows.push(Row {
        scenario: "first full run (-j1)",
        ms: vec![full],
    });
    let mut force = Vec::new();
    let mut noop = Vec::new();
    let mut status = Vec::new();
    let mut param = Vec::new();
    let mut revert = Vec::new();
    for r in 0..runs {
        noop.push(time(exe, d, &["-q", "run"])?);
        status.push(time(exe, d, &["-q", "status"])?);
        if late {
            let k = format!("params.late_k={}", 1000 + r); // never seen before
            param.push(time(exe, d, &["-q", "--set", &k, "run"])?);
            revert.push(time(exe, d, &["-q", "run"])?);
        }
    }
    for _ in 0..runs.min(3) {
        let names: Vec<String> = [
            "prep", "sweep", "agg", "clean", "feat", "model_a", "model_b", "eval",
        ]
        .iter()
        .filter(|n| pipeline.contains(&format!("  {n}:\n")))
        .map(|n| n.to_string())
        .collect();
        let mut args = vec!["-q", "run", "-j", "1"];
        for n in &names {
            args.push("--force");
            args.push(n);
        }
        force.push(time(exe, d, &args)?);
    }
    let noop_med = {
        let mut v = noop.clone();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    rows.push(Row {
        scenario: "force rerun of every stage (-j1)",
        ms: force.clone(),
    });
    rows.push(Row {
        scenario: "(a) no-op rerun",
        ms: noop,
    });
    rows.push(Row {
        scenario: "(c) status",
        ms: status,
    });
    if late {
        rows.push(Row {
            scenario: "(b) change late param",
            ms: param,
        });
        rows.push(Row {
            scenario: "revert param (restore)",
            ms: revert,
        });
    }
    let mut f = force;
    f.sort_by(f64::total_cmp);
    Ok((rows, f[f.len() / 2] - noop_med))
}

pub fn main(_g: &Global, _reg: &Registry, a: Args) -> u8 {
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => {
            eprintln!("error: cannot find the pipeline binary: {e}");
            return 1;
        }
    };
    let runs = a.runs.max(1);
    println!(
        "pipeline bench-engine: wall ms per `pipeline` process, median (min–max) of {runs} runs; trivial stages\n"
    );
    let peers6 = [
        ("(a) no-op rerun", "5", "1,690", "1,540"),
        ("(b) change late param", "32", "2,800", "1,740"),
        ("(c) status", "4", "1,360", "1,040"),
        ("revert param (restore)", "39", "2,700", "1,990"),
    ];
    let peers200 = [
        ("(a) no-op rerun", "63", "2,500", "4,720"),
        ("(b) change late param", "78", "3,250", "10,700"),
        ("(c) status", "80", "1,730", "3,280"),
        ("revert param (restore)", "68", "3,270", "10,500"),
    ];
    let cases: [(String, String, &[PeerRow]); 3] = [
        ("6 stages".into(), six_stages(), &peers6),
        (
            "200 stages (prep → 198-way matrix → agg)".into(),
            sweep(198),
            &peers200,
        ),
        (
            format!(
                "{} stages (prep → {}-way matrix → agg)",
                a.sweep + 2,
                a.sweep
            ),
            sweep(a.sweep),
            &[],
        ),
    ];
    for (title, pipeline, peers) in &cases {
        match bench(&exe, pipeline, runs, true) {
            Ok((rows, executed_ms)) => {
                println!("## {title}\n");
                println!("| scenario | pipeline (ms) | make (ms) | Snakemake (ms) | DVC (ms) |");
                println!("|---|---|---|---|---|");
                for r in rows {
                    let peer = peers.iter().find(|p| p.0 == r.scenario);
                    let (m, s, d) = peer.map(|p| (p.1, p.2, p.3)).unwrap_or(("–", "–", "–"));
                    println!("| {} | {} | {m} | {s} | {d} |", r.scenario, summary(&r.ms));
                }
                let stages = if title.starts_with('6') {
                    6
                } else {
                    pipeline
                        .split("range: [0, ")
                        .nth(1)
                        .and_then(|s| s.split(']').next())
                        .and_then(|s| s.parse::<usize>().ok())
                        .unwrap_or(0)
                        + 2
                };
                println!(
                    "\noverhead per executed trivial stage (forced -j1 run minus no-op): {:.3} ms\n",
                    executed_ms / stages as f64
                );
            }
            Err(e) => {
                eprintln!("error: {e}");
                return 1;
            }
        }
    }
    println!(
        "Peers: median wall time on the same kind of shared 2-vCPU machine (research notes, run 5);"
    );
    println!("make is an mtime-only floor. DVC 3.67.1, Snakemake 9.27.1, GNU make 4.3.");
    0
}

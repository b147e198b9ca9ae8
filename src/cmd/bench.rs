//! `pipeline bench-engine`: measures the engine's overhead on generated pipelines of trivial
//! stages in temp dirs, and the same shapes in the peers that are installed here: GNU make
//! (an mtime-only floor), Snakemake and DVC. Every figure is measured in this run; a peer
//! that is not on PATH is reported as "not installed", never given a number.
//!
//! Every figure is the wall time of a whole process (start-up included). The machine may be
//! shared and noisy: read ranges, not single numbers.

use crate::Global;
use engine::Registry;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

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

/// A tool measured on the same shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Peer {
    Make,
    Snakemake,
    Dvc,
}

impl Peer {
    fn program(self) -> &'static str {
        match self {
            Peer::Make => "make",
            Peer::Snakemake => "snakemake",
            Peer::Dvc => "dvc",
        }
    }
    fn title(self) -> &'static str {
        match self {
            Peer::Make => "make",
            Peer::Snakemake => "Snakemake",
            Peer::Dvc => "DVC",
        }
    }
    /// The first line of `PROGRAM --version`, or None when it cannot be run.
    fn version(self) -> Option<String> {
        let out = Command::new(self.program())
            .arg("--version")
            .output()
            .ok()?;
        if !out.status.success() {
            return None;
        }
        let text = String::from_utf8_lossy(&out.stdout);
        Some(text.lines().next().unwrap_or("").trim().to_string())
    }
}

/// A shape to measure: named stages, each after some others; `late` stages also read the
/// late param.
struct Shape {
    title: String,
    /// (name, after, reads the late param), in dependency order.
    stages: Vec<(String, Vec<String>, bool)>,
}

/// prep → clean → feat → {model_a, model_b} → eval; `late_k` is read by model_b and eval.
fn six_stages() -> Shape {
    let s = |n: &str, after: &[&str], late: bool| {
        (
            n.to_string(),
            after.iter().map(|a| a.to_string()).collect(),
            late,
        )
    };
    Shape {
        title: "6 stages".into(),
        stages: vec![
            s("prep", &[], false),
            s("clean", &["prep"], false),
            s("feat", &["clean"], false),
            s("model_a", &["feat"], false),
            s("model_b", &["feat"], true),
            s("eval", &["model_a"], true),
        ],
    }
}

/// prep → N-way fan-out → agg; `late_k` is read by agg only.
fn fan_out(n: usize) -> Shape {
    let mut stages = vec![("prep".to_string(), Vec::new(), false)];
    let names: Vec<String> = (0..n).map(|i| format!("sweep_{i}")).collect();
    for name in &names {
        stages.push((name.clone(), vec!["prep".to_string()], false));
    }
    stages.push(("agg".to_string(), names, true));
    Shape {
        title: format!("{} stages (prep → {n}-way matrix → agg)", n + 2),
        stages,
    }
}

/// The pipeline file of a shape: a fan-out is one matrix stage, as a user would write it.
fn pipeline_yaml(shape: &Shape) -> String {
    let fan = shape.stages.len() - 2;
    let mut p = String::from("version: 1\nseed: 1\nparams:\n  late_k: 1\nstages:\n");
    if shape.stages.iter().any(|s| s.0 == "agg") {
        p += &format!(
            "  prep:\n    uses: sleep\n    params: {{ms: 0, tag: prep}}\n  sweep:\n    uses: sleep\n    matrix: {{trial: {{range: [0, {fan}]}}}}\n    params: {{ms: 0, tag: \"${{matrix.trial}}\"}}\n    inputs: {{after: prep.done}}\n  agg:\n    uses: sleep\n    params: {{ms: 0, tag: \"${{params.late_k}}\"}}\n    inputs: {{after: sweep.done}}\n"
        );
        return p;
    }
    for (name, after, late) in &shape.stages {
        let tag = if *late {
            "\"${params.late_k}\"".to_string()
        } else {
            name.clone()
        };
        p += &format!("  {name}:\n    uses: sleep\n    params: {{ms: 0, tag: {tag}}}\n");
        if let Some(a) = after.first() {
            p += &format!("    inputs: {{after: {a}.done}}\n");
        }
    }
    p
}

/// A Makefile of a shape: each stage touches NAME.done; late stages depend on late_k.txt.
fn makefile(shape: &Shape) -> String {
    let ends: Vec<String> = ends(shape).iter().map(|n| format!("{n}.done")).collect();
    let mut m = format!("all: {}\n", ends.join(" "));
    for (name, after, late) in &shape.stages {
        let mut deps: Vec<String> = after.iter().map(|a| format!("{a}.done")).collect();
        if *late {
            deps.push("late_k.txt".into());
        }
        m += &format!("{name}.done: {}\n\t@touch $@\n", deps.join(" "));
    }
    m
}

/// A Snakefile of a shape: late stages take the config value as a param (a change reruns
/// them: Snakemake's default rerun triggers include params).
fn snakefile(shape: &Shape) -> String {
    let ends: Vec<String> = ends(shape)
        .iter()
        .map(|n| format!("\"{n}.done\""))
        .collect();
    let mut s = format!(
        "configfile: \"config.yaml\"\n\nrule all:\n    input: {}\n\n",
        ends.join(", ")
    );
    for (name, after, late) in &shape.stages {
        s += &format!("rule {name}:\n");
        if !after.is_empty() {
            let ins: Vec<String> = after.iter().map(|a| format!("\"{a}.done\"")).collect();
            s += &format!("    input: {}\n", ins.join(", "));
        }
        s += &format!("    output: \"{name}.done\"\n");
        if *late {
            s += "    params: k=config[\"late_k\"]\n";
        }
        s += "    shell: \"touch {output}\"\n\n";
    }
    s
}

/// A dvc.yaml of a shape: late stages declare the param `late_k` of params.yaml. Each stage
/// writes its own name, so that outputs differ.
fn dvc_yaml(shape: &Shape) -> String {
    let mut d = String::from("stages:\n");
    for (name, after, late) in &shape.stages {
        d += &format!("  {name}:\n    cmd: echo {name} > {name}.done\n");
        if !after.is_empty() {
            d += "    deps:\n";
            for a in after {
                d += &format!("      - {a}.done\n");
            }
        }
        if *late {
            d += "    params:\n      - late_k\n";
        }
        d += &format!("    outs:\n      - {name}.done\n");
    }
    d
}

/// Stages nothing depends on.
fn ends(shape: &Shape) -> Vec<&str> {
    shape
        .stages
        .iter()
        .filter(|(n, _, _)| !shape.stages.iter().any(|(_, after, _)| after.contains(n)))
        .map(|(n, _, _)| n.as_str())
        .collect()
}

fn time(program: &Path, dir: &Path, args: &[&str], ok_codes: &[i32]) -> Result<f64, String> {
    let t = Instant::now();
    let out = Command::new(program)
        .current_dir(dir)
        .args(args)
        .output()
        .map_err(|e| format!("cannot start {}: {e}", program.display()))?;
    let ms = t.elapsed().as_secs_f64() * 1000.0;
    let code = out.status.code().unwrap_or(-1);
    if !out.status.success() && !ok_codes.contains(&code) {
        return Err(format!(
            "`{} {}` in {} failed ({}): {}",
            program.display(),
            args.join(" "),
            dir.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(ms)
}

fn write(dir: &Path, file: &str, text: &str) -> Result<(), String> {
    std::fs::write(dir.join(file), text).map_err(|e| format!("cannot write {file}: {e}"))
}

const FIRST: &str = "first full run (-j1)";
const FORCE: &str = "force rerun of every stage (-j1)";
const NOOP: &str = "(a) no-op rerun";
const NOOP_PLANNED: &str = "(a) no-op rerun, planned (no no-op record)";
const STATUS: &str = "(c) status";
const STATUS_PLANNED: &str = "(c) status, planned (no no-op record)";
const PARAM: &str = "(b) change late param";
const REVERT: &str = "revert param (restore)";

/// Scenario → wall ms of each run.
type Rows = Vec<(&'static str, Vec<f64>)>;

fn push(rows: &mut Rows, scenario: &'static str, ms: f64) {
    match rows.iter_mut().find(|r| r.0 == scenario) {
        Some(r) => r.1.push(ms),
        None => rows.push((scenario, vec![ms])),
    }
}

/// pipeline on a shape; also the per-stage overhead of an executed trivial stage.
fn bench_pipeline(exe: &Path, shape: &Shape, runs: usize) -> Result<(Rows, f64), String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let d = dir.path();
    write(d, "pipeline.yaml", &pipeline_yaml(shape))?;
    let mut rows = Rows::new();
    push(
        &mut rows,
        FIRST,
        time(exe, d, &["-q", "run", "-j", "1"], &[])?,
    );
    // A result younger than two seconds is not trusted by its stat identity, so a no-op
    // rerun right after the first run would not write its no-op record.
    std::thread::sleep(std::time::Duration::from_millis(2100));
    let records = d.join("artifacts").join("noop");
    for r in 0..runs {
        // Without the no-op records: the first rerun after any change, which plans.
        let _ = std::fs::remove_dir_all(&records);
        push(&mut rows, NOOP_PLANNED, time(exe, d, &["-q", "run"], &[])?);
        push(
            &mut rows,
            STATUS_PLANNED,
            time(exe, d, &["-q", "status"], &[])?,
        );
        // Replayed from the records those two wrote.
        push(&mut rows, NOOP, time(exe, d, &["-q", "run"], &[])?);
        push(&mut rows, STATUS, time(exe, d, &["-q", "status"], &[])?);
        let k = format!("params.late_k={}", 1000 + r); // never seen before
        push(
            &mut rows,
            PARAM,
            time(exe, d, &["-q", "--set", &k, "run"], &[])?,
        );
        push(&mut rows, REVERT, time(exe, d, &["-q", "run"], &[])?);
    }
    let matrix = shape.stages.len() > 6;
    let names: &[&str] = if matrix {
        &["prep", "sweep", "agg"]
    } else {
        &["prep", "clean", "feat", "model_a", "model_b", "eval"]
    };
    let mut args = vec!["-q", "run", "-j", "1"];
    for n in names {
        args.push("--force");
        args.push(n);
    }
    for _ in 0..runs.min(3) {
        push(&mut rows, FORCE, time(exe, d, &args, &[])?);
    }
    let med = |s: &str| median(&rows.iter().find(|r| r.0 == s).expect("measured").1);
    // A forced run plans, so its overhead is counted from the planned no-op.
    let per_stage = (med(FORCE) - med(NOOP_PLANNED)) / shape.stages.len() as f64;
    Ok((rows, per_stage))
}

/// A peer on a shape, in a temp dir of its own.
fn bench_peer(peer: Peer, shape: &Shape, runs: usize) -> Result<Rows, String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let d = dir.path();
    let prog = Path::new(peer.program());
    let mut rows = Rows::new();
    match peer {
        Peer::Make => {
            write(d, "Makefile", &makefile(shape))?;
            write(d, "late_k.txt", "1\n")?;
            push(&mut rows, FIRST, time(prog, d, &["-s", "-j1"], &[])?);
            for r in 0..runs {
                push(&mut rows, NOOP, time(prog, d, &["-s"], &[])?);
                // -q: exit 0 when up to date, 1 when something would run.
                push(&mut rows, STATUS, time(prog, d, &["-q"], &[1])?);
                write(d, "late_k.txt", &format!("{}\n", 1000 + r))?;
                push(&mut rows, PARAM, time(prog, d, &["-s"], &[])?);
                // make knows only mtimes: the revert is one more rebuild.
                write(d, "late_k.txt", "1\n")?;
                push(&mut rows, REVERT, time(prog, d, &["-s"], &[])?);
            }
            for _ in 0..runs.min(3) {
                push(&mut rows, FORCE, time(prog, d, &["-s", "-B", "-j1"], &[])?);
            }
        }
        Peer::Snakemake => {
            write(d, "Snakefile", &snakefile(shape))?;
            write(d, "config.yaml", "late_k: 1\n")?;
            let base = ["--cores", "1"];
            let run = |extra: &[&str]| -> Result<f64, String> {
                let mut a: Vec<&str> = base.to_vec();
                a.extend_from_slice(extra);
                time(prog, d, &a, &[])
            };
            push(&mut rows, FIRST, run(&[])?);
            for r in 0..runs {
                push(&mut rows, NOOP, run(&[])?);
                push(&mut rows, STATUS, run(&["--dry-run"])?);
                let k = format!("late_k={}", 1000 + r);
                push(&mut rows, PARAM, run(&["--config", &k])?);
                push(&mut rows, REVERT, run(&[])?);
            }
            for _ in 0..runs.min(3) {
                push(&mut rows, FORCE, run(&["--forceall"])?);
            }
        }
        Peer::Dvc => {
            write(d, "dvc.yaml", &dvc_yaml(shape))?;
            write(d, "params.yaml", "late_k: 1\n")?;
            time(prog, d, &["init", "--no-scm", "-q"], &[])?;
            push(&mut rows, FIRST, time(prog, d, &["repro", "-q"], &[])?);
            for r in 0..runs {
                push(&mut rows, NOOP, time(prog, d, &["repro", "-q"], &[])?);
                push(&mut rows, STATUS, time(prog, d, &["status", "-q"], &[1])?);
                write(d, "params.yaml", &format!("late_k: {}\n", 1000 + r))?;
                push(&mut rows, PARAM, time(prog, d, &["repro", "-q"], &[])?);
                write(d, "params.yaml", "late_k: 1\n")?;
                push(&mut rows, REVERT, time(prog, d, &["repro", "-q"], &[])?);
            }
            for _ in 0..runs.min(3) {
                push(
                    &mut rows,
                    FORCE,
                    time(prog, d, &["repro", "-q", "-f"], &[])?,
                );
            }
        }
    }
    Ok(rows)
}

fn median(ms: &[f64]) -> f64 {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn summary(ms: &[f64]) -> String {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    if v.len() == 1 {
        return format!("{:.1}", v[0]);
    }
    format!("{:.1} ({:.1}–{:.1})", median(&v), v[0], v[v.len() - 1])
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
    let peer_runs = a.peer_runs.max(1);
    let mut peers: Vec<(Peer, Option<String>)> = Vec::new();
    for p in &a.peers {
        if !peers.iter().any(|(q, _)| q == p) {
            peers.push((*p, p.version()));
        }
    }
    println!(
        "pipeline bench-engine: wall ms per process, median (min–max) of {runs} runs for pipeline \
         and {peer_runs} for the peers, all measured now on this machine (load {}); trivial stages\n",
        std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|l| l.split(' ').next().map(str::to_string))
            .unwrap_or_else(|| "unknown".into())
    );
    for (p, v) in &peers {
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
    let shapes = [
        (six_stages(), true),
        (fan_out(198), true),
        (fan_out(a.sweep), false),
    ];
    for (shape, with_peers) in &shapes {
        let (rows, per_stage) = match bench_pipeline(&exe, shape, runs) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {e}");
                return 1;
            }
        };
        let mut columns: Vec<(String, Option<Rows>)> = Vec::new();
        if *with_peers {
            for (p, v) in &peers {
                let measured = match v {
                    None => None,
                    Some(_) => match bench_peer(*p, shape, peer_runs) {
                        Ok(r) => Some(r),
                        Err(e) => {
                            eprintln!("error: {}: {e}", p.title());
                            return 1;
                        }
                    },
                };
                columns.push((p.title().to_string(), measured));
            }
        }
        println!("## {}\n", shape.title);
        let mut head = String::from("| scenario | pipeline (ms) |");
        let mut rule = String::from("|---|---|");
        for (t, _) in &columns {
            head += &format!(" {t} (ms) |");
            rule += "---|";
        }
        println!("{head}\n{rule}");
        for (scenario, ms) in &rows {
            let mut line = format!("| {scenario} | {} |", summary(ms));
            for (_, col) in &columns {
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
    println!(
        "make is an mtime-only floor: its status is `make -q`, and reverting a param rebuilds. \
         Snakemake: `--cores 1`, status `--dry-run`, the param through `--config`. DVC: \
         `init --no-scm`, `repro -q`, status `status -q`, the param in params.yaml."
    );
    0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shape_has_the_same_stages_and_late_readers_in_each_tool() {
        for shape in [six_stages(), fan_out(5)] {
            let mk = makefile(&shape);
            let sm = snakefile(&shape);
            let dv = dvc_yaml(&shape);
            for (name, _, late) in &shape.stages {
                assert!(
                    mk.contains(&format!("\n{name}.done:")),
                    "{name} in Makefile"
                );
                assert!(sm.contains(&format!("rule {name}:")), "{name} in Snakefile");
                assert!(dv.contains(&format!("  {name}:\n")), "{name} in dvc.yaml");
                let mk_line = mk
                    .lines()
                    .find(|l| l.starts_with(&format!("{name}.done:")))
                    .unwrap();
                assert_eq!(mk_line.contains("late_k.txt"), *late, "{mk_line}");
            }
            let lates = shape.stages.iter().filter(|s| s.2).count();
            assert_eq!(sm.matches("config[\"late_k\"]").count(), lates);
            assert_eq!(dv.matches("- late_k").count(), lates);
        }
        assert_eq!(ends(&six_stages()), vec!["model_b", "eval"]);
        assert_eq!(ends(&fan_out(3)), vec!["agg"]);
    }

    #[test]
    fn the_make_project_is_up_to_date_after_one_run_and_stale_after_a_param_change() {
        if Peer::Make.version().is_none() {
            return; // no make here: nothing to check against
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write(d, "Makefile", &makefile(&six_stages())).unwrap();
        write(d, "late_k.txt", "1\n").unwrap();
        let make = Path::new("make");
        time(make, d, &["-s"], &[]).unwrap();
        for n in ["prep", "clean", "feat", "model_a", "model_b", "eval"] {
            assert!(d.join(format!("{n}.done")).exists(), "{n}.done");
        }
        assert!(time(make, d, &["-q"], &[]).is_ok(), "up to date");
        std::thread::sleep(std::time::Duration::from_millis(20));
        write(d, "late_k.txt", "2\n").unwrap();
        assert!(
            time(make, d, &["-q"], &[]).is_err(),
            "stale after the change"
        );
    }
}

//! What `pipeline bench-engine` measures: the engine's overhead on generated pipelines of
//! trivial stages in temp dirs ([`shapes`]), and the same shapes in the peers that are
//! installed here: GNU make (an mtime-only floor), Snakemake and DVC. Every figure is the
//! wall time of a whole process (start-up included), measured in this run; a peer that is
//! not on PATH is never given a number. The command line (`cmd::bench`) renders the tables.

pub mod shapes;

use shapes::pipeline_yaml;
use shapes::{Shape, dvc_yaml, makefile, snakefile};
use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// A tool measured on the same shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Peer {
    Make,
    Snakemake,
    Dvc,
}

impl Peer {
    pub fn program(self) -> &'static str {
        match self {
            Peer::Make => "make",
            Peer::Snakemake => "snakemake",
            Peer::Dvc => "dvc",
        }
    }
    pub fn title(self) -> &'static str {
        match self {
            Peer::Make => "make",
            Peer::Snakemake => "Snakemake",
            Peer::Dvc => "DVC",
        }
    }
    /// The first line of `PROGRAM --version`, or None when it cannot be run.
    pub fn version(self) -> Option<String> {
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

/// The wall ms of one run of `program` in `dir`; an exit code other than 0 or `ok_codes`
/// is an error with its stderr.
pub fn time(program: &Path, dir: &Path, args: &[&str], ok_codes: &[i32]) -> Result<f64, String> {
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

/// Writes `dir/file`.
pub fn write(dir: &Path, file: &str, text: &str) -> Result<(), String> {
    std::fs::write(dir.join(file), text).map_err(|e| format!("cannot write {file}: {e}"))
}

pub const FIRST: &str = "first full run (-j1)";
pub const FORCE: &str = "force rerun of every stage (-j1)";
pub const NOOP: &str = "(a) no-op rerun";
pub const NOOP_PLANNED: &str = "(a) no-op rerun, planned (no no-op record)";
pub const STATUS: &str = "(c) status";
pub const STATUS_PLANNED: &str = "(c) status, planned (no no-op record)";
pub const PARAM: &str = "(b) change late param";
pub const REVERT: &str = "revert param (restore)";

/// Scenario → wall ms of each run.
pub type Rows = Vec<(&'static str, Vec<f64>)>;

fn push(rows: &mut Rows, scenario: &'static str, ms: f64) {
    match rows.iter_mut().find(|r| r.0 == scenario) {
        Some(r) => r.1.push(ms),
        None => rows.push((scenario, vec![ms])),
    }
}

/// pipeline on a shape; also the per-stage overhead of an executed trivial stage.
pub fn bench_pipeline(exe: &Path, shape: &Shape, runs: usize) -> Result<(Rows, f64), String> {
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
pub fn bench_peer(peer: Peer, shape: &Shape, runs: usize) -> Result<Rows, String> {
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

/// The median (the upper one of an even count).
pub fn median(ms: &[f64]) -> f64 {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `median (min–max)`, or the one value.
pub fn summary(ms: &[f64]) -> String {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    if v.len() == 1 {
        return format!("{:.1}", v[0]);
    }
    format!("{:.1} ({:.1}–{:.1})", median(&v), v[0], v[v.len() - 1])
}

#[cfg(test)]
mod tests {
    use super::shapes::*;
    use super::*;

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

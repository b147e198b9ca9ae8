//! What `pipeline bench-engine` measures: the engine's overhead on generated pipelines of
//! trivial `command` stages in temp dirs ([`shapes`]), and the same shapes, running the same
//! shell commands, in the peers that are installed here: GNU make (an mtime-only floor),
//! Snakemake and DVC. Every figure is the wall time and the CPU time (user + system, the
//! process and everything it started) of a whole process, start-up included, measured in
//! this run; a peer that is not on PATH is never given a number.
//!
//! The tools are interleaved: each measurement of a scenario runs every tool once, one after
//! the other (pipeline, make, pipeline, make, ...), so that a machine whose speed drifts
//! (other work starting, a CPU clocking down) moves both sides of a ratio alike. The tables
//! are rendered by [`report`]; the command line (`cmd::bench`) parses the flags.

pub mod report;
pub mod shapes;

use shapes::{Shape, dvc_yaml, makefile, pipeline_stage_names, pipeline_yaml, snakefile};
use std::path::{Path, PathBuf};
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
    /// Whether one run takes seconds (so it is measured `--peer-runs` times, not `--runs`).
    pub fn slow(self) -> bool {
        !matches!(self, Peer::Make)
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

/// One timed process: its wall time and the CPU time of it and its descendants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub wall_ms: f64,
    pub cpu_ms: f64,
}

/// The user + system ms of every waited-for descendant of this process so far.
fn children_cpu_ms() -> f64 {
    // SAFETY: getrusage(2) fills the struct it is given.
    let u = unsafe {
        let mut u: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut u);
        u
    };
    let ms = |t: libc::timeval| t.tv_sec as f64 * 1000.0 + t.tv_usec as f64 / 1000.0;
    ms(u.ru_utime) + ms(u.ru_stime)
}

/// One run of `program` in `dir`; an exit code other than 0 or `ok_codes` is an error with
/// its stderr. The bench starts one process at a time, so the growth of the children's CPU
/// time across the run is this process's.
pub fn time(program: &Path, dir: &Path, args: &[&str], ok_codes: &[i32]) -> Result<Sample, String> {
    let cpu = children_cpu_ms();
    let t = Instant::now();
    let out = Command::new(program)
        .current_dir(dir)
        .args(args)
        .output()
        .map_err(|e| format!("cannot start {}: {e}", program.display()))?;
    let wall_ms = t.elapsed().as_secs_f64() * 1000.0;
    let cpu_ms = children_cpu_ms() - cpu;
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
    Ok(Sample { wall_ms, cpu_ms })
}

/// Writes `dir/file`.
pub fn write(dir: &Path, file: &str, text: &str) -> Result<(), String> {
    std::fs::write(dir.join(file), text).map_err(|e| format!("cannot write {file}: {e}"))
}

/// What is measured, in the order of a round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    First,
    /// pipeline only: the no-op records removed first, so it plans (the first rerun after
    /// any change).
    NoopPlanned,
    StatusPlanned,
    Noop,
    Status,
    Param,
    Revert,
    Force,
}

/// The scenarios of one round, after the first run and before the forced runs.
pub const ROUND: [Scenario; 6] = [
    Scenario::NoopPlanned,
    Scenario::StatusPlanned,
    Scenario::Noop,
    Scenario::Status,
    Scenario::Param,
    Scenario::Revert,
];

impl Scenario {
    pub fn label(self) -> &'static str {
        match self {
            Scenario::First => "first full run (-j1)",
            Scenario::NoopPlanned => "(a) no-op rerun, planned (no no-op record)",
            Scenario::StatusPlanned => "(c) status, planned (no no-op record)",
            Scenario::Noop => "(a) no-op rerun",
            Scenario::Status => "(c) status",
            Scenario::Param => "(b) change late param (-j1)",
            Scenario::Revert => "revert param (restore)",
            Scenario::Force => "force rerun of every stage (-j1)",
        }
    }
}

/// Scenario → the samples of each run.
pub type Rows = Vec<(Scenario, Vec<Sample>)>;

/// The samples of `scenario` in `rows` (empty if it was not measured).
pub fn samples(rows: &Rows, scenario: Scenario) -> &[Sample] {
    rows.iter()
        .find(|r| r.0 == scenario)
        .map(|r| r.1.as_slice())
        .unwrap_or_default()
}

/// The tools measured on a shape, and those left out with why. The large sweep is
/// pipeline's and make's only: Snakemake and DVC take minutes per run of 200 stages, and
/// hours at 1,202.
pub fn tools_at_size(
    tools: &[Tool],
    large: bool,
) -> (Vec<Tool>, Vec<(&'static str, &'static str)>) {
    let kept = |t: &&Tool| !large || matches!(t, Tool::Pipeline(_) | Tool::Peer(Peer::Make));
    let measured = tools.iter().filter(kept).cloned().collect();
    let left = tools.iter().filter(|t| !kept(t));
    (
        measured,
        left.map(|t| (t.title(), "not measured at this size"))
            .collect(),
    )
}

/// A tool measured: `pipeline` (this binary) or a peer.
#[derive(Debug, Clone, PartialEq)]
pub enum Tool {
    Pipeline(PathBuf),
    Peer(Peer),
}

impl Tool {
    pub fn title(&self) -> &'static str {
        match self {
            Tool::Pipeline(_) => "pipeline",
            Tool::Peer(p) => p.title(),
        }
    }
    fn program(&self) -> &Path {
        match self {
            Tool::Pipeline(exe) => exe,
            Tool::Peer(p) => Path::new(p.program()),
        }
    }
}

/// One tool on one shape, in a temp dir of its own, and what it measured.
pub struct Subject {
    pub tool: Tool,
    dir: tempfile::TempDir,
    /// The stages a forced pipeline run names.
    force: Vec<String>,
    pub rows: Rows,
}

/// Writes the files of `tool`'s project for `shape` into `d` (made if missing), and
/// initialises DVC's repository.
pub fn write_project(d: &Path, tool: &Tool, shape: &Shape) -> Result<(), String> {
    std::fs::create_dir_all(d).map_err(|e| format!("cannot create {}: {e}", d.display()))?;
    match tool {
        Tool::Pipeline(_) => write(d, "pipeline.yaml", &pipeline_yaml(shape))?,
        Tool::Peer(Peer::Make) => {
            write(d, "Makefile", &makefile(shape))?;
            write(d, "late_k.txt", "1\n")?;
        }
        Tool::Peer(Peer::Snakemake) => {
            write(d, "Snakefile", &snakefile(shape))?;
            write(d, "config.yaml", "late_k: 1\n")?;
        }
        Tool::Peer(Peer::Dvc) => {
            write(d, "dvc.yaml", &dvc_yaml(shape))?;
            write(d, "params.yaml", "late_k: 1\n")?;
            time(tool.program(), d, &["init", "--no-scm", "-q"], &[])?;
        }
    }
    Ok(())
}

impl Subject {
    /// Writes the tool's files for `shape` (and initialises DVC's repository).
    pub fn new(tool: Tool, shape: &Shape) -> Result<Subject, String> {
        let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
        write_project(dir.path(), &tool, shape)?;
        Ok(Subject {
            tool,
            dir,
            force: pipeline_stage_names(shape),
            rows: Rows::new(),
        })
    }

    /// Runs `scenario` once (`round` numbers the late param's new value) and keeps its
    /// sample; a scenario the tool has no form of is skipped.
    pub fn step(&mut self, scenario: Scenario, round: usize) -> Result<(), String> {
        let d = self.dir.path().to_path_buf();
        let k = 1000 + round; // a late param value never seen before
        let (args, ok): (Vec<String>, &[i32]) = match (&self.tool, scenario) {
            (Tool::Pipeline(_), _) => (self.pipeline_args(scenario, k)?, &[]),
            (Tool::Peer(p), _) => match peer_args(*p, &d, scenario, k)? {
                Some(a) => a,
                None => return Ok(()),
            },
        };
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let sample = time(self.tool.program(), &d, &args, ok)?;
        match self.rows.iter_mut().find(|r| r.0 == scenario) {
            Some(r) => r.1.push(sample),
            None => self.rows.push((scenario, vec![sample])),
        }
        Ok(())
    }

    fn pipeline_args(&self, scenario: Scenario, k: usize) -> Result<Vec<String>, String> {
        let a = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        Ok(match scenario {
            Scenario::First => a(&["-q", "run", "-j", "1"]),
            Scenario::NoopPlanned | Scenario::StatusPlanned => {
                // Without its no-op record (the other command's is kept): the first rerun
                // after any change, which plans.
                let command = if scenario == Scenario::NoopPlanned {
                    "run"
                } else {
                    "status"
                };
                let record = self
                    .dir
                    .path()
                    .join("artifacts")
                    .join("noop")
                    .join(format!("pipeline.{command}.json"));
                let _ = std::fs::remove_file(&record);
                a(&["-q", command])
            }
            Scenario::Noop => a(&["-q", "run"]),
            Scenario::Status => a(&["-q", "status"]),
            Scenario::Param => a(&[
                "-q",
                "--set",
                &format!("params.late_k={k}"),
                "run",
                "-j",
                "1",
            ]),
            Scenario::Revert => a(&["-q", "run", "-j", "1"]),
            Scenario::Force => {
                let mut v = a(&["-q", "run", "-j", "1"]);
                for n in &self.force {
                    v.push("--force".into());
                    v.push(n.clone());
                }
                v
            }
        })
    }
}

/// A tool's arguments and the exit codes that are not failures.
type Invocation = (Vec<String>, &'static [i32]);

/// A peer's arguments for `scenario` (None: it has no such form) and the exit codes that
/// are not failures; the param change and its revert rewrite the peer's param file first.
fn peer_args(
    peer: Peer,
    d: &Path,
    scenario: Scenario,
    k: usize,
) -> Result<Option<Invocation>, String> {
    use Scenario::*;
    if matches!(scenario, NoopPlanned | StatusPlanned) {
        return Ok(None);
    }
    let (file, line) = match peer {
        Peer::Make => ("late_k.txt", "{}\n"),
        Peer::Snakemake => ("", ""), // the value goes on the command line
        Peer::Dvc => ("params.yaml", "late_k: {}\n"),
    };
    if !file.is_empty() && matches!(scenario, Param | Revert) {
        let v = if scenario == Param { k } else { 1 };
        write(d, file, &line.replace("{}", &v.to_string()))?;
    }
    let k_config = format!("late_k={k}");
    let (args, ok): (Vec<&str>, &'static [i32]) = match (peer, scenario) {
        // make knows only mtimes: the revert is one more rebuild. -q: exit 1 when
        // something would run.
        (Peer::Make, First | Noop | Param | Revert) => (vec!["-s", "-j1"], &[]),
        (Peer::Make, Status) => (vec!["-q"], &[1]),
        (Peer::Make, _) => (vec!["-s", "-B", "-j1"], &[]),
        (Peer::Snakemake, First | Noop | Revert) => (vec!["--cores", "1"], &[]),
        (Peer::Snakemake, Status) => (vec!["--cores", "1", "--dry-run"], &[]),
        (Peer::Snakemake, Param) => (vec!["--cores", "1", "--config", &k_config], &[]),
        (Peer::Snakemake, _) => (vec!["--cores", "1", "--forceall"], &[]),
        (Peer::Dvc, First | Noop | Param | Revert) => (vec!["repro", "-q"], &[]),
        (Peer::Dvc, Status) => (vec!["status", "-q"], &[1]),
        (Peer::Dvc, _) => (vec!["repro", "-q", "-f"], &[]),
    };
    Ok(Some((args.iter().map(|s| s.to_string()).collect(), ok)))
}

/// How many times each scenario is measured.
#[derive(Debug, Clone, Copy)]
pub struct Runs {
    /// pipeline and make.
    pub fast: usize,
    /// Snakemake and DVC (seconds per run): they join the first this many rounds.
    pub slow: usize,
}

/// Every tool on `shape`, interleaved: the first runs one after the other, then each round
/// (after a pause of 2.1 s) runs each scenario in every tool in turn, then the forced runs
/// (at most 3) likewise.
pub fn bench_shape(tools: &[Tool], shape: &Shape, runs: Runs) -> Result<Vec<Subject>, String> {
    let mut subjects = tools
        .iter()
        .map(|t| Subject::new(t.clone(), shape))
        .collect::<Result<Vec<_>, _>>()?;
    let in_round = |s: &Subject, r: usize| match &s.tool {
        Tool::Peer(p) if p.slow() => r < runs.slow,
        _ => true,
    };
    for s in &mut subjects {
        s.step(Scenario::First, 0)?;
    }
    for r in 0..runs.fast {
        // A result younger than two seconds is not trusted by its stat identity, so a no-op
        // rerun right after the first run, or after the last round's param change and
        // revert (which publish results), would not write its no-op record.
        std::thread::sleep(std::time::Duration::from_millis(2100));
        for scenario in ROUND {
            for s in subjects.iter_mut().filter(|s| in_round(s, r)) {
                s.step(scenario, r)?;
            }
        }
    }
    for r in 0..runs.fast.min(3) {
        for s in subjects.iter_mut().filter(|s| in_round(s, r)) {
            s.step(Scenario::Force, r)?;
        }
    }
    Ok(subjects)
}

/// The median (the upper one of an even count).
pub fn median(ms: &[f64]) -> f64 {
    let mut v = ms.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The median wall and CPU ms of some samples (None when there are none).
pub fn medians(s: &[Sample]) -> Option<(f64, f64)> {
    if s.is_empty() {
        return None;
    }
    let wall: Vec<f64> = s.iter().map(|x| x.wall_ms).collect();
    let cpu: Vec<f64> = s.iter().map(|x| x.cpu_ms).collect();
    Some((median(&wall), median(&cpu)))
}

/// The wall and CPU ms per executed stage: a forced run of every stage minus the no-op
/// that does the same planning (the planned no-op for pipeline, whose forced run plans; the
/// no-op for a peer), over the number of stages.
pub fn per_stage(s: &Subject, stages: usize) -> Option<(f64, f64)> {
    let base = match s.tool {
        Tool::Pipeline(_) => Scenario::NoopPlanned,
        Tool::Peer(_) => Scenario::Noop,
    };
    let (fw, fc) = medians(samples(&s.rows, Scenario::Force))?;
    let (bw, bc) = medians(samples(&s.rows, base))?;
    let n = stages as f64;
    Some(((fw - bw) / n, (fc - bc) / n))
}

#[cfg(test)]
mod tests {
    use super::shapes::*;
    use super::*;

    #[test]
    fn the_large_sweep_measures_pipeline_and_make_only() {
        let all = vec![
            Tool::Pipeline(PathBuf::from("/bin/pipeline")),
            Tool::Peer(Peer::Make),
            Tool::Peer(Peer::Snakemake),
            Tool::Peer(Peer::Dvc),
        ];
        let (small, none) = tools_at_size(&all, false);
        assert_eq!(small, all);
        assert!(none.is_empty());
        let (large, left) = tools_at_size(&all, true);
        assert_eq!(large, all[..2].to_vec());
        assert_eq!(
            left,
            [
                ("Snakemake", "not measured at this size"),
                ("DVC", "not measured at this size")
            ]
        );
    }

    #[test]
    fn the_make_project_is_up_to_date_after_one_run_and_stale_after_a_param_change() {
        if Peer::Make.version().is_none() {
            return; // no make here: nothing to check against
        }
        let mut s = Subject::new(Tool::Peer(Peer::Make), &six_stages()).unwrap();
        s.step(Scenario::First, 0).unwrap();
        let d = s.dir.path().to_path_buf();
        for n in ["prep", "clean", "feat", "model_a", "model_b", "eval"] {
            assert!(d.join(format!("{n}.done")).exists(), "{n}.done");
        }
        assert_eq!(
            std::fs::read_to_string(d.join("eval.done")).unwrap(),
            "eval 1\n"
        );
        let make = Path::new("make");
        assert!(time(make, &d, &["-q"], &[]).is_ok(), "up to date");
        std::thread::sleep(std::time::Duration::from_millis(20));
        s.step(Scenario::Param, 4).unwrap();
        assert_eq!(
            std::fs::read_to_string(d.join("eval.done")).unwrap(),
            "eval 1004\n"
        );
        assert_eq!(samples(&s.rows, Scenario::Param).len(), 1);
        // A planned no-op is pipeline's alone.
        s.step(Scenario::NoopPlanned, 0).unwrap();
        assert!(samples(&s.rows, Scenario::NoopPlanned).is_empty());
    }

    #[test]
    fn the_cpu_time_of_a_child_is_counted() {
        let busy = "i=0; while [ $i -lt 200000 ]; do i=$((i+1)); done";
        let s = time(Path::new("sh"), Path::new("."), &["-c", busy], &[]).unwrap();
        assert!(s.cpu_ms > 1.0 && s.cpu_ms <= s.wall_ms * 1.2 + 5.0, "{s:?}");
        let e = time(Path::new("sh"), Path::new("."), &["-c", "exit 3"], &[]).unwrap_err();
        assert!(e.contains("failed"), "{e}");
        assert!(time(Path::new("sh"), Path::new("."), &["-c", "exit 3"], &[3]).is_ok());
    }

    #[test]
    fn per_stage_overhead_is_the_forced_run_minus_the_matching_no_op() {
        let sample = |w: f64| Sample {
            wall_ms: w,
            cpu_ms: w / 2.0,
        };
        let mut s = Subject::new(Tool::Pipeline(PathBuf::from("pipeline")), &six_stages()).unwrap();
        s.rows = vec![
            (
                Scenario::NoopPlanned,
                vec![sample(4.0), sample(5.0), sample(40.0)],
            ),
            (Scenario::Noop, vec![sample(1.0)]),
            (
                Scenario::Force,
                vec![sample(17.0), sample(16.0), sample(99.0)],
            ),
        ];
        assert_eq!(per_stage(&s, 6), Some((2.0, 1.0)));
        s.tool = Tool::Peer(Peer::Make);
        assert_eq!(per_stage(&s, 6), Some((16.0 / 6.0, 8.0 / 6.0)));
    }
}

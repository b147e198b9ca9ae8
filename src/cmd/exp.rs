//! `pipeline exp ...`: experiments and sweeps.
//!
//! - `exp run SWEEP [-j N] [--publish]`: every member of a sweep declared under
//!   `experiments:`, in one plan (shared store and upstream work, one progress display);
//! - `exp list`, `exp show [NAME|SWEEP ...] [--metric M]`: one row per experiment, the
//!   baseline first: state, overrides, chosen metrics;
//! - `exp diff A B` (either may be `baseline`): overrides, resolved params, metrics with
//!   deltas, and the artifacts that differ;
//! - `exp plot`: a matrix stage's metric against one of its axes, one curve per experiment,
//!   or a sweep's metric as a heat map over two grid keys (SVG, PNG and a table);
//! - `exp rm NAME`, `exp promote NAME`.

use super::metrics::format_value;
use super::{default_jobs, fail, pipeline_file, print_json, write_stdout};
use crate::Global;
use crate::progress::progress_sink;
use engine::EngineError;
use engine::ops::run::RunOptions;
use engine::plan::{Plan, PlanOptions, PlanScope};
use engine::record::experiment::{Experiment, RunState};
use engine::record::metrics::StageMetrics;
use engine::store::Store;
use engine::store::lock::{Lock, is_group};
use engine::{Registry, Workspace};
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[derive(clap::Subcommand)]
pub enum Command {
    /// Run every member of a sweep declared under `experiments:` in the pipeline file.
    Run(RunArgs),
    /// List the experiments (the baseline first).
    List,
    /// One row per experiment: state, overrides, chosen metrics.
    Show(ShowArgs),
    /// Compare two experiments (either may be `baseline`): params, metrics, artifacts.
    Diff(DiffArgs),
    /// Plot across experiments: a matrix stage's metric against an axis (--by), or a sweep's
    /// metric as a heat map over two grid keys.
    Plot(PlotArgs),
    /// Remove an experiment (a sweep: every member).
    Rm(RmArgs),
    /// Make an experiment the baseline: its overrides written into the pipeline file, its
    /// lock and results replacing the baseline's.
    Promote(PromoteArgs),
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// The sweep (a name under `experiments:`).
    pub sweep: String,
    /// Worker threads (default: number of CPUs).
    #[arg(short, long, value_parser = super::parse_jobs)]
    pub jobs: Option<usize>,
    /// Execute this stage even if cached (repeatable).
    #[arg(long, value_name = "STAGE")]
    pub force: Vec<String>,
    /// Also publish each member's results under experiments/SWEEP/MEMBER/results/.
    #[arg(long)]
    pub publish: bool,
    #[command(flatten)]
    pub executor: super::executor::ExecutorArgs,
    /// Read through a remote cache (a URL or a name under `remotes:`) [default:
    /// PIPELINE_REMOTE, else the declared default]; `pipeline push --exp SWEEP` uploads.
    #[arg(long, value_name = "URL|NAME")]
    pub remote: Option<String>,
    /// Use no remote, even a declared default or PIPELINE_REMOTE.
    #[arg(long, conflicts_with = "remote")]
    pub no_remote: bool,
}

#[derive(clap::Args)]
pub struct ShowArgs {
    /// Experiments or sweeps to show (default: all).
    pub names: Vec<String>,
    /// Metric columns, as STAGE.METRIC (default: the metrics the sweeps declare).
    #[arg(long = "metric", value_name = "STAGE.METRIC")]
    pub metrics: Vec<String>,
}

#[derive(clap::Args)]
pub struct DiffArgs {
    pub a: String,
    pub b: String,
    /// List every metric, not only those that differ.
    #[arg(long)]
    pub all: bool,
}

#[derive(clap::Args)]
pub struct PlotArgs {
    /// Experiments (and sweeps, for their members) to plot; with --by the baseline is always
    /// included. A single sweep without --by draws its heat map.
    pub names: Vec<String>,
    /// The metric, as STAGE.METRIC (e.g. fig9_trial.wrong_fraction).
    #[arg(long, value_name = "STAGE.METRIC")]
    pub metric: String,
    /// Overlay: the matrix axis of STAGE on the x axis (e.g. error_rate).
    #[arg(long, value_name = "AXIS")]
    pub by: Option<String>,
    /// Heat map: the grid key across (default: the sweep's first).
    #[arg(long, value_name = "KEY")]
    pub x: Option<String>,
    /// Heat map: the grid key down (default: the sweep's second, if any).
    #[arg(long, value_name = "KEY")]
    pub y: Option<String>,
    /// Heat map: how the members of a cell combine: mean, min, max or at-least:T.
    #[arg(long, default_value = "mean")]
    pub aggregate: String,
    /// Overlay: multiply the metric by this (e.g. 100 for percent).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Output directory [default: experiments/plots/ for an overlay, experiments/SWEEP/ for
    /// a heat map].
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct RmArgs {
    pub names: Vec<String>,
}

#[derive(clap::Args)]
pub struct PromoteArgs {
    pub name: String,
}

pub fn main(g: &Global, reg: &Registry, c: Command) -> u8 {
    let r = match c {
        Command::Run(a) => run(g, reg, a),
        Command::List => list(g, reg),
        Command::Show(a) => show(g, reg, a),
        Command::Diff(a) => diff(g, reg, a),
        Command::Plot(a) => plot(g, reg, a),
        Command::Rm(a) => rm(g, a),
        Command::Promote(a) => promote(g, reg, a),
    };
    match r {
        Ok(code) => code,
        Err(e) => fail(&e),
    }
}

fn base_workspace(g: &Global) -> Result<Workspace, EngineError> {
    let file = pipeline_file(g).map_err(|_| {
        EngineError::Usage("no pipeline file (see `pipeline init`, or -f FILE)".into())
    })?;
    Ok(Workspace::for_pipeline_file(&file))
}

fn no_overrides(g: &Global, what: &str) -> Result<(), EngineError> {
    if !g.set.is_empty() || g.exp.is_some() {
        return Err(EngineError::Usage(format!(
            "`pipeline exp {what}` takes no --set or --exp: a sweep's shared overrides go under its `set:` in the pipeline file, experiments are named as arguments"
        )));
    }
    Ok(())
}

fn run(g: &Global, reg: &Registry, a: RunArgs) -> Result<u8, EngineError> {
    no_overrides(g, "run")?;
    let ws = base_workspace(g)?;
    let plan = engine::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &[],
        PlanScope::Sweep(a.sweep.clone()),
        g.plan_options(),
    )?;
    let interrupt = engine::exec::executor::Interrupt::default();
    let executor = a.executor.choice(&interrupt).map_err(EngineError::Usage)?;
    let remote = if a.no_remote {
        None
    } else {
        super::remotes::chosen(&ws, &plan, a.remote.as_deref())
            .and_then(|c| c.as_ref().map(super::remotes::open).transpose())?
    };
    let opts = RunOptions {
        targets: Vec::new(),
        force: a.force,
        jobs: a.jobs.unwrap_or_else(default_jobs).max(1),
        executor,
        interrupt,
        remote,
        push: false,
        noop: None,
    };
    let mut sink = progress_sink(g);
    let quiet = g.quiet;
    let mut notice = |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    };
    let report = engine::ops::sweep::run_sweep(
        &ws,
        &plan,
        &a.sweep,
        &opts,
        a.publish,
        sink.as_mut(),
        &mut notice,
    )?;
    drop(sink);
    if g.json {
        print_json(&report);
    } else if !g.quiet {
        let done = report
            .members
            .iter()
            .filter(|m| m.state == RunState::Done)
            .count();
        eprintln!(
            "sweep `{}`: {} members ({done} done), {} instances: {} executed, {} cached{}{} in {:.0} ms; written under {}/",
            report.sweep,
            report.members.len(),
            report.executed + report.cached + report.failed + report.skipped,
            report.executed,
            report.cached,
            if report.failed > 0 {
                format!(", {} failed", report.failed)
            } else {
                String::new()
            },
            if report.skipped > 0 {
                format!(", {} skipped", report.skipped)
            } else {
                String::new()
            },
            report.duration_ms,
            rel(&ws, &ws.experiments_dir().join(&report.sweep)),
        );
        eprintln!(
            "`pipeline exp show {}` tabulates them; `pipeline exp plot {} --metric STAGE.METRIC` draws a heat map",
            report.sweep, report.sweep
        );
    }
    for f in &report.failures {
        eprintln!("error: stage {} failed: {}", f.instance, f.message);
    }
    Ok(if report.ok { 0 } else { 1 })
}

fn rel(ws: &Workspace, p: &Path) -> String {
    p.strip_prefix(&ws.dir).unwrap_or(p).display().to_string()
}

/// One row of `exp list` / `exp show`.
#[derive(Debug, Clone, Serialize)]
struct Row {
    name: String,
    /// done, partial, failed, stale (the lock no longer matches the pipeline file), or
    /// missing (the baseline without a lock).
    state: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    sweep: Option<String>,
    /// The overrides, as key → value (what differs from the baseline).
    params: BTreeMap<String, Value>,
    /// The chosen metrics (absent ones as null).
    metrics: BTreeMap<String, Option<f64>>,
}

fn override_map(overrides: &[String]) -> BTreeMap<String, Value> {
    overrides
        .iter()
        .filter_map(|o| {
            let (k, v) = o.split_once('=')?;
            Some((
                k.trim().to_string(),
                engine::file::parse_override_value(v)
                    .unwrap_or_else(|_| serde_json::Value::String(v.to_string())),
            ))
        })
        .collect()
}

/// The baseline's metrics and state.
fn baseline_row(
    ws: &Workspace,
    reg: &Registry,
    options: PlanOptions,
    store: &Store,
) -> Result<(Row, StageMetrics), EngineError> {
    let Some(lock) = engine::store::locks::read_lock(ws, &mut |_| {}) else {
        return Ok((
            Row {
                name: "baseline".into(),
                state: "missing".into(),
                sweep: None,
                params: BTreeMap::new(),
                metrics: BTreeMap::new(),
            },
            StageMetrics::new(),
        ));
    };
    let plan = engine::plan::load(&ws.pipeline_file, reg, &[], options)?;
    let stale = !engine::ops::verify::lock_matches(&plan, &lock, store)?.is_empty();
    let complete = plan
        .stages
        .iter()
        .filter(|s| s.group.is_none())
        .all(|s| lock.stage(&s.name).is_some());
    let (metrics, _) = engine::record::metrics::from_lock(&lock, store, &ws.results_dir);
    Ok((
        Row {
            name: "baseline".into(),
            state: if stale {
                "stale"
            } else if complete {
                "done"
            } else {
                "partial"
            }
            .into(),
            sweep: None,
            params: BTreeMap::new(),
            metrics: BTreeMap::new(),
        },
        metrics,
    ))
}

/// An experiment's state: as its last run left it, or `stale` if its lock no longer matches
/// the pipeline file with its overrides.
fn experiment_state(
    ws: &Workspace,
    reg: &Registry,
    options: PlanOptions,
    store: &Store,
    e: &Experiment,
) -> Result<String, EngineError> {
    let Some(ews) = ws.for_experiment(&e.meta.name) else {
        return Ok("invalid".into());
    };
    let Some(lock) = engine::store::locks::read_lock(&ews, &mut |_| {}) else {
        return Ok("partial".into());
    };
    let scope = if e.meta.targets.is_empty() {
        PlanScope::All
    } else {
        PlanScope::Targets(e.meta.targets.clone())
    };
    let plan =
        match engine::plan::load_scope(&ws.pipeline_file, reg, &e.meta.overrides, scope, options) {
            Ok(p) => p,
            // Overrides the pipeline file no longer accepts: certainly stale.
            Err(_) => return Ok("stale".into()),
        };
    if !engine::ops::verify::lock_matches(&plan, &lock, store)?.is_empty() {
        return Ok("stale".into());
    }
    Ok(e.meta.state.as_str().into())
}

/// The experiments named (sweeps expand to their members); all when `names` is empty.
fn select(ws: &Workspace, names: &[String]) -> Result<Vec<Experiment>, EngineError> {
    let all = engine::record::experiment::list(ws)?;
    if names.is_empty() {
        return Ok(all);
    }
    let mut out = Vec::new();
    for n in names {
        if n == "baseline" {
            continue;
        }
        let hits: Vec<&Experiment> = all
            .iter()
            .filter(|e| e.meta.name == *n || e.meta.name.starts_with(&format!("{n}/")))
            .collect();
        if hits.is_empty() {
            engine::record::experiment::read(ws, n)?;
        }
        for h in hits {
            if !out.iter().any(|e: &Experiment| e.meta.name == h.meta.name) {
                out.push(h.clone());
            }
        }
    }
    Ok(out)
}

fn declared_metrics(
    ws: &Workspace,
    reg: &Registry,
    options: PlanOptions,
    names: &[String],
) -> Vec<String> {
    let Ok(plan) = engine::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &[],
        PlanScope::Targets(Vec::new()),
        options,
    ) else {
        return Vec::new();
    };
    let mut out: Vec<String> = Vec::new();
    for s in &plan.sweeps {
        if names.is_empty()
            || names
                .iter()
                .any(|n| n == &s.name || n.starts_with(&format!("{}/", s.name)))
        {
            for m in &s.metrics {
                if !out.contains(m) {
                    out.push(m.clone());
                }
            }
        }
    }
    out
}

fn rows(
    g: &Global,
    reg: &Registry,
    names: &[String],
    metric_names: &[String],
) -> Result<(Vec<Row>, Vec<String>), EngineError> {
    let ws = base_workspace(g)?;
    let store = Store::open(&ws.store_dir);
    let exps = select(&ws, names)?;
    let mut chosen: Vec<String> = metric_names.to_vec();
    if chosen.is_empty() {
        chosen = declared_metrics(&ws, reg, g.plan_options(), names);
    }
    let mut out = Vec::new();
    let want_baseline = names.is_empty() || names.iter().any(|n| n == "baseline");
    if want_baseline {
        let (mut row, metrics) = baseline_row(&ws, reg, g.plan_options(), &store)?;
        let flat = engine::record::metrics::flatten(&metrics);
        row.metrics = chosen
            .iter()
            .map(|m| (m.clone(), flat.get(m).copied()))
            .collect();
        out.push(row);
    }
    for e in &exps {
        let flat = engine::record::metrics::flatten(&e.metrics);
        out.push(Row {
            name: e.meta.name.clone(),
            state: experiment_state(&ws, reg, g.plan_options(), &store, e)?,
            sweep: e.meta.sweep.clone(),
            params: override_map(&e.meta.overrides),
            metrics: chosen
                .iter()
                .map(|m| (m.clone(), flat.get(m).copied()))
                .collect(),
        });
    }
    Ok((out, chosen))
}

fn print_rows(rows: &[Row], metrics: &[String]) -> std::io::Result<()> {
    let mut table: Vec<Vec<String>> = Vec::new();
    let mut header = vec![
        "experiment".to_string(),
        "state".to_string(),
        "overrides".to_string(),
    ];
    header.extend(metrics.iter().cloned());
    table.push(header);
    for r in rows {
        let mut line = vec![
            r.name.clone(),
            r.state.clone(),
            if r.params.is_empty() {
                "–".to_string()
            } else {
                r.params
                    .iter()
                    .map(|(k, v)| format!("{k}={}", short_value(v)))
                    .collect::<Vec<_>>()
                    .join(" ")
            },
        ];
        for m in metrics {
            line.push(
                r.metrics
                    .get(m)
                    .copied()
                    .flatten()
                    .map(format_value)
                    .unwrap_or_else(|| "–".into()),
            );
        }
        table.push(line);
    }
    let widths: Vec<usize> = (0..table[0].len())
        .map(|c| {
            table
                .iter()
                .map(|r| r[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for r in &table {
        let cells: Vec<String> = r
            .iter()
            .zip(&widths)
            .enumerate()
            .map(|(i, (c, w))| {
                if i >= 3 {
                    format!("{c:>w$}")
                } else {
                    format!("{c:w$}")
                }
            })
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    write_stdout(&out)
}

fn short_value(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn list(g: &Global, reg: &Registry) -> Result<u8, EngineError> {
    no_overrides(g, "list")?;
    let (rows, _) = rows(g, reg, &[], &[])?;
    if g.json {
        print_json(&rows);
    } else {
        let _ = print_rows(&rows, &[]);
    }
    Ok(0)
}

fn show(g: &Global, reg: &Registry, a: ShowArgs) -> Result<u8, EngineError> {
    no_overrides(g, "show")?;
    let (rows, metrics) = rows(g, reg, &a.names, &a.metrics)?;
    if g.json {
        print_json(&serde_json::json!({"metrics": metrics, "experiments": rows}));
    } else {
        let _ = print_rows(&rows, &metrics);
    }
    Ok(0)
}

/// An experiment (or the baseline) loaded for comparison.
struct Side {
    name: String,
    overrides: Vec<String>,
    lock: Lock,
    metrics: StageMetrics,
    targets: Vec<String>,
}

fn side(ws: &Workspace, name: &str) -> Result<Side, EngineError> {
    let store = Store::open(&ws.store_dir);
    if name == "baseline" {
        let lock = engine::store::locks::read_lock(ws, &mut |_| {}).ok_or_else(|| {
            EngineError::Failed(format!(
                "no {}; run `pipeline run` first",
                ws.lock_file.display()
            ))
        })?;
        let (metrics, _) = engine::record::metrics::from_lock(&lock, &store, &ws.results_dir);
        return Ok(Side {
            name: name.into(),
            overrides: Vec::new(),
            lock,
            metrics,
            targets: Vec::new(),
        });
    }
    let e = engine::record::experiment::read(ws, name)?;
    let ews = ws
        .for_experiment(name)
        .ok_or_else(|| EngineError::Usage(format!("`{name}` is not an experiment name")))?;
    let lock = engine::store::locks::read_lock(&ews, &mut |_| {}).ok_or_else(|| {
        EngineError::Failed(format!(
            "experiment `{name}` has no lock ({}); run it again",
            ews.lock_file.display()
        ))
    })?;
    Ok(Side {
        name: name.into(),
        overrides: e.meta.overrides,
        lock,
        metrics: e.metrics,
        targets: e.meta.targets,
    })
}

#[derive(Serialize)]
struct ParamChange {
    key: String,
    a: Option<Value>,
    b: Option<Value>,
}

#[derive(Serialize)]
struct MetricChange {
    metric: String,
    a: Option<f64>,
    b: Option<f64>,
    delta: Option<f64>,
}

#[derive(Serialize)]
struct StageParams {
    stage: String,
    changes: Vec<String>,
}

#[derive(Serialize)]
struct ArtifactDiff {
    /// Stages (in the pipeline's order) whose recorded outputs differ.
    stages: Vec<String>,
    /// The first of them and its differing outputs.
    first: Option<(String, Vec<String>)>,
    /// Stages in one lock only.
    only_a: Vec<String>,
    only_b: Vec<String>,
}

#[derive(Serialize)]
struct DiffReport {
    a: String,
    b: String,
    overrides: Vec<ParamChange>,
    params: Vec<StageParams>,
    metrics: Vec<MetricChange>,
    artifacts: ArtifactDiff,
}

fn diff(g: &Global, reg: &Registry, a: DiffArgs) -> Result<u8, EngineError> {
    no_overrides(g, "diff")?;
    let ws = base_workspace(g)?;
    let sa = side(&ws, &a.a)?;
    let sb = side(&ws, &a.b)?;
    // Overrides, by key.
    let (ma, mb) = (override_map(&sa.overrides), override_map(&sb.overrides));
    // A key one side does not override has the value the file writes.
    let text = std::fs::read_to_string(&ws.pipeline_file)
        .map_err(|e| EngineError::Failed(format!("{}: {e}", ws.pipeline_file.display())))?;
    let raw: engine::file::RawPipeline = engine::file::parse_yaml(&text, &ws.pipeline_file_name())?;
    let written = |k: &str| engine::plan::sweep::written_value(&raw, k);
    let keys: BTreeSet<&String> = ma.keys().chain(mb.keys()).collect();
    let overrides: Vec<ParamChange> = keys
        .into_iter()
        .map(|k| ParamChange {
            key: k.clone(),
            a: ma.get(k).cloned().or_else(|| written(k)),
            b: mb.get(k).cloned().or_else(|| written(k)),
        })
        .filter(|c| c.a != c.b)
        .collect();
    // Resolved params of the stages both plans hold.
    let plan_of = |s: &Side| -> Result<Plan<'_>, EngineError> {
        let scope = if s.targets.is_empty() {
            PlanScope::All
        } else {
            PlanScope::Targets(s.targets.clone())
        };
        Ok(engine::plan::load_scope(
            &ws.pipeline_file,
            reg,
            &s.overrides,
            scope,
            g.plan_options(),
        )?)
    };
    let (pa, pb) = (plan_of(&sa)?, plan_of(&sb)?);
    let mut params = Vec::new();
    for st in pa.stages.iter().filter(|s| s.group.is_none()) {
        let Some(j) = pb.stage_index(&st.name) else {
            continue;
        };
        let other = &pb.stages[j];
        let mut changes = Vec::new();
        let (ia, ib) = (
            &pa.instances[st.instances.clone()],
            &pb.instances[other.instances.clone()],
        );
        if ia.len() != ib.len() {
            changes.push(format!("{} → {} instances", ia.len(), ib.len()));
        }
        if let (Some(x), Some(y)) = (ia.first(), ib.first()) {
            engine::ops::status::param_diff("", &x.params, &y.params, &mut changes);
            if x.seed != y.seed && !st.is_matrix() {
                changes.push(format!("seed {} → {}", x.seed, y.seed));
            }
        }
        if !changes.is_empty() {
            params.push(StageParams {
                stage: st.name.clone(),
                changes,
            });
        }
    }
    // Metrics, by STAGE.METRIC.
    let (fa, fb) = (
        engine::record::metrics::flatten(&sa.metrics),
        engine::record::metrics::flatten(&sb.metrics),
    );
    let keys: BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    let metrics: Vec<MetricChange> = keys
        .into_iter()
        .filter(|k| a.all || fa.get(*k) != fb.get(*k))
        .map(|k| {
            let (x, y) = (fa.get(k).copied(), fb.get(k).copied());
            MetricChange {
                metric: k.clone(),
                a: x,
                b: y,
                delta: x.zip(y).map(|(x, y)| y - x),
            }
        })
        .collect();
    // Artifacts, in the first lock's order.
    let mut art = ArtifactDiff {
        stages: Vec::new(),
        first: None,
        only_a: Vec::new(),
        only_b: Vec::new(),
    };
    for (name, st) in &sa.lock.stages {
        match sb.lock.stage(name) {
            None => art.only_a.push(name.clone()),
            Some(other) => {
                if other.outputs != st.outputs {
                    let outs: Vec<String> = st
                        .outputs
                        .keys()
                        .chain(other.outputs.keys())
                        .collect::<BTreeSet<_>>()
                        .into_iter()
                        .filter(|o| st.outputs.get(*o) != other.outputs.get(*o))
                        .cloned()
                        .collect();
                    if art.first.is_none() && !is_group(name) {
                        art.first = Some((name.clone(), outs));
                    }
                    art.stages.push(name.clone());
                }
            }
        }
    }
    for (name, _) in &sb.lock.stages {
        if sa.lock.stage(name).is_none() {
            art.only_b.push(name.clone());
        }
    }
    let report = DiffReport {
        a: sa.name.clone(),
        b: sb.name.clone(),
        overrides,
        params,
        metrics,
        artifacts: art,
    };
    if g.json {
        print_json(&report);
        return Ok(0);
    }
    let mut out = String::new();
    out.push_str(&format!("{} → {}\n", report.a, report.b));
    out.push_str("overrides:\n");
    if report.overrides.is_empty() {
        out.push_str("  (the same)\n");
    }
    for c in &report.overrides {
        let show = |v: &Option<Value>| {
            v.as_ref()
                .map(short_value)
                .unwrap_or_else(|| "(not set)".into())
        };
        out.push_str(&format!("  {}: {} → {}\n", c.key, show(&c.a), show(&c.b)));
    }
    out.push_str("params:\n");
    if report.params.is_empty() {
        out.push_str("  (the same)\n");
    }
    for s in &report.params {
        out.push_str(&format!("  {}: {}\n", s.stage, s.changes.join("; ")));
    }
    out.push_str(if a.all {
        "metrics:\n"
    } else {
        "metrics that differ:\n"
    });
    if report.metrics.is_empty() {
        out.push_str("  (none)\n");
    }
    let w = report
        .metrics
        .iter()
        .map(|m| m.metric.len())
        .max()
        .unwrap_or(0);
    for m in &report.metrics {
        let v = |x: Option<f64>| x.map(format_value).unwrap_or_else(|| "–".into());
        out.push_str(&format!(
            "  {:w$}  {} → {}{}\n",
            m.metric,
            v(m.a),
            v(m.b),
            m.delta
                .map(|d| format!("  ({}{})", if d >= 0.0 { "+" } else { "" }, format_value(d)))
                .unwrap_or_default()
        ));
    }
    out.push_str("artifacts:\n");
    match &report.artifacts.first {
        None if report.artifacts.stages.is_empty() => out.push_str("  (the same)\n"),
        None => out.push_str(&format!(
            "  differ in {}\n",
            report.artifacts.stages.join(", ")
        )),
        Some((s, outs)) => out.push_str(&format!(
            "  first difference: {s} ({}); {} stage(s) differ: {}\n",
            outs.join(", "),
            report.artifacts.stages.len(),
            report.artifacts.stages.join(", ")
        )),
    }
    if !report.artifacts.only_a.is_empty() {
        out.push_str(&format!(
            "  only in {}: {}\n",
            report.a,
            report.artifacts.only_a.join(", ")
        ));
    }
    if !report.artifacts.only_b.is_empty() {
        out.push_str(&format!(
            "  only in {}: {}\n",
            report.b,
            report.artifacts.only_b.join(", ")
        ));
    }
    let _ = write_stdout(&out);
    Ok(0)
}

fn rm(g: &Global, a: RmArgs) -> Result<u8, EngineError> {
    no_overrides(g, "rm")?;
    if a.names.is_empty() {
        return Err(EngineError::Usage(
            "name the experiments to remove (`pipeline exp list` lists them)".into(),
        ));
    }
    let ws = base_workspace(g)?;
    let mut removed = Vec::new();
    for n in &a.names {
        if n == "baseline" {
            return Err(EngineError::Usage(
                "the baseline is the pipeline file as written; it cannot be removed (`pipeline exp promote NAME` replaces it)".into(),
            ));
        }
        removed.extend(engine::record::experiment::remove(&ws, n)?);
    }
    if g.json {
        print_json(&serde_json::json!({"removed": removed}));
    } else if !g.quiet {
        eprintln!(
            "removed {} experiment(s): {}; their store objects stay until `pipeline gc`",
            removed.len(),
            removed.join(", ")
        );
    }
    Ok(0)
}

fn plot(g: &Global, reg: &Registry, a: PlotArgs) -> Result<u8, EngineError> {
    no_overrides(g, "plot")?;
    let ws = base_workspace(g)?;
    let (stage, metric) = a.metric.split_once('.').ok_or_else(|| {
        EngineError::Usage(format!(
            "--metric {}: write STAGE.METRIC, e.g. fig9_trial.wrong_fraction",
            a.metric
        ))
    })?;
    match &a.by {
        Some(axis) => plot_overlay(g, &ws, &a, stage, metric, axis),
        None => plot_heatmap(g, reg, &ws, &a),
    }
}

/// One curve per experiment: the metric's mean over the instances at each value of the
/// axis, with its standard error.
fn plot_overlay(
    g: &Global,
    ws: &Workspace,
    a: &PlotArgs,
    stage: &str,
    metric: &str,
    axis: &str,
) -> Result<u8, EngineError> {
    let store = Store::open(&ws.store_dir);
    let mut names = vec!["baseline".to_string()];
    for e in select(ws, &a.names)? {
        names.push(e.meta.name);
    }
    let title = format!("{stage}.{metric} against {axis}");
    let y_label = if a.scale == 1.0 {
        format!("{metric} (mean ± s.e.)")
    } else {
        format!("{metric} × {} (mean ± s.e.)", format_value(a.scale))
    };
    let mut curves: Vec<stages::sweep::Curve> = Vec::new();
    let mut csv = String::from("experiment,x,mean,standard_error,n\n");
    let mut drawn = 0;
    for name in &names {
        let view = if name == "baseline" {
            ws.clone()
        } else {
            ws.for_experiment(name)
                .ok_or_else(|| EngineError::Usage(format!("`{name}` is not an experiment name")))?
        };
        let Some(lock) = engine::store::locks::read_lock(&view, &mut |_| {}) else {
            continue;
        };
        let Some(block) = lock.stage(stage) else {
            if !g.quiet {
                eprintln!("note: {name} has no stage `{stage}`; left out");
            }
            continue;
        };
        if !block.is_matrix() {
            return Err(EngineError::Usage(format!(
                "stage `{stage}` is not a matrix stage; --by needs one of its matrix axes"
            )));
        }
        let Some(items) = engine::record::metrics::instance_metrics(block, &store) else {
            eprintln!(
                "note: {name}: the per-instance metrics of `{stage}` are not in the store (run it again); left out"
            );
            continue;
        };
        let mut by_x: Vec<(f64, Vec<f64>)> = Vec::new();
        for (label, m) in &items {
            let x = axis_value(label, axis).ok_or_else(|| {
                EngineError::Usage(format!(
                    "`{label}` has no numeric matrix value `{axis}`; --by takes a numeric axis of `{stage}`"
                ))
            })?;
            let Some(&v) = m.get(metric) else { continue };
            match by_x.iter_mut().find(|(bx, _)| *bx == x) {
                Some((_, vs)) => vs.push(v * a.scale),
                None => by_x.push((x, vec![v * a.scale])),
            }
        }
        if by_x.is_empty() {
            return Err(EngineError::Usage(format!(
                "no instance of `{stage}` in {name} records metric `{metric}`"
            )));
        }
        let mut points = Vec::new();
        for (x, vs) in &by_x {
            let n = vs.len() as f64;
            let mean = vs.iter().sum::<f64>() / n;
            let var = if vs.len() > 1 {
                vs.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0)
            } else {
                0.0
            };
            let se = (var / n).sqrt();
            points.push((*x, mean, se));
            csv.push_str(&format!("{name},{x},{mean},{se},{}\n", vs.len()));
        }
        curves.push((name.clone(), points));
        drawn += 1;
    }
    if drawn == 0 {
        return Err(EngineError::Failed(format!(
            "nothing to plot: no experiment records `{stage}` with its per-instance metrics in the store"
        )));
    }
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| ws.experiments_dir().join("plots"));
    let stem = format!("{stage}.{metric}-by-{axis}");
    let (svg, png) = stages::sweep::overlay(&title, axis, &y_label, &curves)
        .map_err(|e| EngineError::Failed(format!("plot: {e}")))?;
    let files = [
        (dir.join(format!("{stem}.svg")), svg),
        (dir.join(format!("{stem}.png")), png),
        (dir.join(format!("{stem}.csv")), csv.into_bytes()),
    ];
    for (p, b) in &files {
        engine::base::atomic::write_beside(p, b)?;
    }
    report_files(
        g,
        ws,
        &files.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>(),
        drawn,
    );
    Ok(0)
}

fn report_files(g: &Global, ws: &Workspace, files: &[PathBuf], series: usize) {
    if g.json {
        print_json(&serde_json::json!({
            "files": files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "series": series,
        }));
    } else if !g.quiet {
        let names: Vec<String> = files.iter().map(|p| rel(ws, p)).collect();
        eprintln!("wrote {} ({series} series)", names.join(", "));
    }
}

/// The value of matrix key `axis` in an instance label `stage[k=v,...]`, as a number.
fn axis_value(label: &str, axis: &str) -> Option<f64> {
    let inner = label.rsplit_once('[')?.1.strip_suffix(']')?;
    inner.split(',').find_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        (k == axis).then(|| v.parse::<f64>().ok()).flatten()
    })
}

fn plot_heatmap(
    g: &Global,
    reg: &Registry,
    ws: &Workspace,
    a: &PlotArgs,
) -> Result<u8, EngineError> {
    let [sweep_name] = a.names.as_slice() else {
        return Err(EngineError::Usage(
            "name one sweep for a heat map (`pipeline exp plot SWEEP --metric STAGE.METRIC`), or give --by AXIS to overlay a matrix stage's metric across experiments".into(),
        ));
    };
    let plan = engine::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &[],
        PlanScope::Targets(Vec::new()),
        g.plan_options(),
    )?;
    let sweep = plan
        .sweeps
        .iter()
        .find(|s| s.name == *sweep_name)
        .ok_or_else(|| {
            EngineError::Usage(format!(
                "no sweep `{sweep_name}` under `experiments:` in {}; without --by, `exp plot` draws a sweep's heat map",
                plan.file
            ))
        })?;
    let keys = sweep.keys();
    let x = a.x.clone().unwrap_or_else(|| keys[0].clone());
    let y = a.y.clone().or_else(|| keys.get(1).cloned());
    for k in std::iter::once(&x).chain(y.iter()) {
        if !keys.contains(k) {
            return Err(EngineError::Usage(format!(
                "`{k}` is not a grid key of sweep `{sweep_name}` (keys: {})",
                keys.join(", ")
            )));
        }
    }
    let agg = stages::sweep::Aggregate::parse(&a.aggregate).map_err(EngineError::Usage)?;
    let mut values = Vec::new();
    let mut found = 0;
    for m in &sweep.members {
        let name = sweep.experiment_name(m);
        let e = engine::record::experiment::read(ws, &name).ok();
        let value = e.as_ref().and_then(|e| {
            engine::record::metrics::flatten(&e.metrics)
                .get(&a.metric)
                .copied()
        });
        found += usize::from(value.is_some());
        values.push(stages::sweep::MemberValue {
            point: m.point.iter().cloned().collect(),
            value,
        });
    }
    if found == 0 {
        return Err(EngineError::Failed(format!(
            "no member of sweep `{sweep_name}` has metric `{}`; run `pipeline exp run {sweep_name}` first (the sweep records its targets' metrics)",
            a.metric
        )));
    }
    let grid =
        stages::sweep::aggregate(&values, &x, y.as_deref(), agg).map_err(EngineError::Usage)?;
    let title = format!("{sweep_name}: {}", grid.describe(&a.metric));
    let heat = grid.heatmap(&title, &a.metric, 2);
    let table = grid.table(2).map_err(EngineError::Failed)?;
    let dir = a
        .output
        .clone()
        .unwrap_or_else(|| ws.experiments_dir().join(sweep_name));
    let stem = format!("heatmap-{}", a.metric);
    let svg = heat
        .render_svg()
        .map_err(|e| EngineError::Failed(format!("heat map: {e}")))?;
    let png = heat
        .render_png(heat.size.0, heat.size.1)
        .map_err(|e| EngineError::Failed(format!("heat map: {e}")))?;
    let md = format!(
        "{title} ({found} of {} members have it)\n\n{}",
        sweep.members.len(),
        table.to_markdown()
    );
    let files = [
        (dir.join(format!("{stem}.svg")), svg.into_bytes()),
        (dir.join(format!("{stem}.png")), png),
        (dir.join(format!("{stem}.md")), md.clone().into_bytes()),
    ];
    for (p, b) in &files {
        engine::base::atomic::write_beside(p, b)?;
    }
    if !g.json && !g.quiet {
        let _ = write_stdout(&md);
    }
    report_files(
        g,
        ws,
        &files.iter().map(|(p, _)| p.clone()).collect::<Vec<_>>(),
        1,
    );
    Ok(0)
}

fn promote(g: &Global, reg: &Registry, a: PromoteArgs) -> Result<u8, EngineError> {
    no_overrides(g, "promote")?;
    let ws = base_workspace(g)?;
    let e = engine::record::experiment::read(&ws, &a.name)?;
    if !e.meta.targets.is_empty() || e.meta.state != RunState::Done {
        return Err(EngineError::Usage(format!(
            "experiment `{}` is {} (targets: {}); promote needs a complete run of the whole pipeline: `pipeline run --exp {}`",
            a.name,
            e.meta.state.as_str(),
            if e.meta.targets.is_empty() {
                "all".to_string()
            } else {
                e.meta.targets.join(", ")
            },
            a.name
        )));
    }
    let report = engine::ops::promote::promote(&ws, reg, &e.meta, g.plan_options())?;
    if g.json {
        print_json(&report);
    } else if !g.quiet {
        eprintln!(
            "promoted `{}`: {} now holds {}; {} and {} file(s) under results/ rewritten. `pipeline verify` checks it; the experiment stays until `pipeline exp rm {}`",
            a.name,
            ws.pipeline_file_name(),
            if report.edits.is_empty() {
                "the same text (no overrides)".to_string()
            } else {
                report.edits.join(", ")
            },
            rel(&ws, &ws.lock_file),
            report.published.len(),
            a.name
        );
    }
    Ok(0)
}

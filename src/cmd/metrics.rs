//! `pipeline metrics [STAGE...] [--exp NAME] [--json]`: the metrics a lock records, as
//! `STAGE.METRIC` (a matrix stage's summarised over its instances: `.mean`, `.min`, `.max`,
//! `.n`). Read from the store, or from the published `results/<stage>/metrics.json` copies
//! on a fresh clone.

use super::{print_json, view};
use crate::Global;
use crate::error::{CmdResult, Outcome};
use engine::EngineError;
use engine::Registry;
use engine::store::Store;

#[derive(clap::Args)]
pub struct Args {
    /// Only these stages (default: all).
    pub stages: Vec<String>,
}

pub fn main(g: &Global, _reg: &Registry, a: Args) -> CmdResult {
    let (ws, _, _) = view(g)?;
    let Some(lock) = engine::store::locks::read_lock(&ws, &mut |m| eprintln!("note: {m}")) else {
        return Err(EngineError::Failed(format!(
            "no {}; run `pipeline run{}` first",
            ws.lock_file.display(),
            ws.experiment
                .as_ref()
                .map(|e| format!(" --exp {e}"))
                .unwrap_or_default()
        ))
        .into());
    };
    for s in &a.stages {
        if lock.stage(s).is_none() {
            let names: Vec<&str> = lock.plain_stages().map(|(n, _)| n.as_str()).collect();
            let hint = engine::base::names::nearest(s, names.iter().copied())
                .map(|c| format!(" (did you mean `{c}`?)"))
                .unwrap_or_default();
            return Err(EngineError::Usage(format!(
                "no stage `{s}` in {}{hint}",
                ws.lock_file.display()
            ))
            .into());
        }
    }
    let store = Store::open(&ws.store_dir);
    let (mut metrics, missing) = engine::record::metrics::from_lock(&lock, &store, &ws.results_dir);
    if !a.stages.is_empty() {
        metrics.retain(|s, _| a.stages.contains(s));
    }
    if g.json {
        print_json(&serde_json::json!({
            "experiment": ws.experiment,
            "metrics": metrics,
            "flat": engine::record::metrics::flatten(&metrics),
            "unavailable": missing.stages,
        }));
        return Ok(Outcome::Success);
    }
    let flat = engine::record::metrics::flatten(&metrics);
    let width = flat.keys().map(|k| k.chars().count()).max().unwrap_or(0);
    let mut out = String::new();
    for (k, v) in &flat {
        out.push_str(&format!("{k:width$}  {}\n", format_value(*v)));
    }
    if super::write_stdout(&out).is_err() {
        return Ok(Outcome::Success);
    }
    if !missing.stages.is_empty() && !g.quiet {
        eprintln!(
            "note: no metrics available for {} (their objects are not in this store: nothing computed them here yet; `pipeline run` computes them, or restores them from a remote with --remote)",
            missing.stages.join(", ")
        );
    }
    Ok(Outcome::Success)
}

/// A metric for people: integers as integers, others with up to 6 significant decimals.
pub fn format_value(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else if v.abs() >= 1e-3 {
        let s = format!("{v:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:e}")
    }
}

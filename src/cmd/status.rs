//! `pipeline status [STAGE...] [--why]`: what a run would do, without executing.

use super::{print_json, recorded_view};
use crate::Global;
use crate::error::{CmdResult, Outcome};
use engine::Registry;
use engine::ops::status::{Action, StatusRequest};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Stages to consider (default: all).
    pub targets: Vec<String>,
    /// Give the exact reason for every stage that would run.
    #[arg(long)]
    pub why: bool,
    /// Consider these stages forced, as `run --force` would.
    #[arg(long, value_name = "STAGE")]
    pub force: Vec<String>,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let (ws, overrides, scope) = recorded_view(g)?;
    let request = StatusRequest {
        overrides,
        scope,
        targets: a.targets.clone(),
        force: a.force.clone(),
        plan: g.plan_options(),
    };
    let outcome = engine::ops::status::status_pipeline(&ws, reg, request)?;
    // The process ends after this command: freeing a plan of thousands of instances
    // would only add to its time.
    let outcome = std::mem::ManuallyDrop::new(outcome);
    print_report(g, a.why, &outcome.report)
}

/// Prints a status report (JSON with --json), with the reasons when `why` (also `run -n`'s
/// output).
pub(super) fn print_report(
    g: &Global,
    why: bool,
    report: &engine::ops::status::StatusReport,
) -> CmdResult {
    if g.json {
        print_json(report);
        return Ok(Outcome::Success);
    }
    // A sweep's member stages are summed up in one line per sweep unless --why asks.
    let shown: Vec<&engine::ops::status::StageStatus> = report
        .stages
        .iter()
        .filter(|s| s.group.is_none() || (why && s.action != Action::UpToDate))
        .collect();
    let mut groups: Vec<(String, usize, std::collections::BTreeMap<&str, usize>)> = Vec::new();
    for s in report.stages.iter().filter(|s| s.group.is_some()) {
        let g = s.group.clone().unwrap_or_default();
        if !groups.iter().any(|(n, _, _)| *n == g) {
            groups.push((g.clone(), 0, Default::default()));
        }
        if let Some(e) = groups.iter_mut().find(|(n, _, _)| *n == g) {
            e.1 += 1;
            *e.2.entry(s.action.as_str()).or_default() += 1;
        }
    }
    let width = shown
        .iter()
        .map(|s| s.stage.len())
        .chain(groups.iter().map(|(n, _, _)| n.len()))
        .max()
        .unwrap_or(5);
    for s in shown {
        let counts = if s.instances > 1 {
            let parts: Vec<String> = s.counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
            format!(" ({} instances: {})", s.instances, parts.join(", "))
        } else {
            String::new()
        };
        println!("{:width$}  {}{counts}", s.stage, s.action.as_str());
        if why && s.action != Action::UpToDate {
            for r in s.reasons.iter().take(6) {
                if s.instances > 1 {
                    println!(
                        "{:width$}    {} of {}: {} (first: {})",
                        "", r.count, s.instances, r.text, r.first
                    );
                } else {
                    println!("{:width$}    {}", "", r.text);
                }
            }
            if s.reasons.len() > 6 {
                println!(
                    "{:width$}    … {} more distinct reasons (--json lists all)",
                    "",
                    s.reasons.len() - 6
                );
            }
        }
    }
    for (name, n, counts) in &groups {
        let parts: Vec<String> = counts.iter().map(|(k, c)| format!("{c} {k}")).collect();
        println!("{name:width$}  {n} member stages: {}", parts.join(", "));
    }
    for (remote, labels) in &report.from_remotes {
        let shown: Vec<&str> = labels.iter().take(5).map(String::as_str).collect();
        let more = labels.len().saturating_sub(shown.len());
        println!(
            "from remote {remote}, unchecked by the lock: {}{}",
            shown.join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            }
        );
    }
    if report.up_to_date && !g.quiet {
        eprintln!("everything is up to date");
    }
    Ok(Outcome::Success)
}

//! `pipeline status [STAGE...] [--why]`: what a run would do, without executing.

use super::{fail, load_recorded as load, print_json};
use crate::Global;
use engine::Registry;
use engine::status::Action;

#[derive(clap::Args)]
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

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    let (ws, plan) = match load(g, reg) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let report = match engine::status::status(&ws, &plan, &a.targets, &a.force) {
        Ok(r) => r,
        Err(e) => return fail(&e),
    };
    if g.json {
        print_json(&report);
        return 0;
    }
    let width = report
        .stages
        .iter()
        .map(|s| s.stage.len())
        .max()
        .unwrap_or(5);
    for s in &report.stages {
        let counts = if s.instances > 1 {
            let parts: Vec<String> = s.counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
            format!(" ({} instances: {})", s.instances, parts.join(", "))
        } else {
            String::new()
        };
        println!("{:width$}  {}{counts}", s.stage, s.action.as_str());
        if a.why && s.action != Action::UpToDate {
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
    if report.up_to_date && !g.quiet {
        eprintln!("everything is up to date");
    }
    0
}

//! Robustness over a sweep's members: how many members meet each of a list of criteria on
//! their metrics, as counts with 95 % Wilson intervals, and which members miss. The
//! `robustness` kind puts it into the pipeline; the paper pipeline runs it over 20 pipeline
//! seeds (20 simulated robots, each with its own trials, network and model) for the
//! recognition band and Fig. 9's target, so the headline says how often a result holds, not
//! only that it holds at seed 2007.
//!
//! Nothing here knows what a metric means: a criterion is a list of metrics that must all
//! lie within `[at_least, at_most]` (either end optional).

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Table, format_fixed};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

use crate::interval::{count_with_interval, wilson};
use crate::outputs::{output_tables, table_outputs};

/// One criterion: every metric in `metrics` within `[at_least, at_most]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criterion {
    /// What it says, for the table ("every action's error in 10–15 %").
    pub label: String,
    pub metrics: Vec<String>,
    #[serde(default)]
    pub at_least: Option<f64>,
    #[serde(default)]
    pub at_most: Option<f64>,
}

impl Criterion {
    /// Whether `m` meets it; `None` when `m` lacks one of the metrics.
    pub fn holds(&self, m: &BTreeMap<String, f64>) -> Option<bool> {
        let mut ok = true;
        for name in &self.metrics {
            let v = *m.get(name)?;
            // The same rounding tolerance as the recognition band's check.
            ok &= self.at_least.is_none_or(|lo| v >= lo - 1e-12);
            ok &= self.at_most.is_none_or(|hi| v <= hi + 1e-12);
        }
        Some(ok)
    }
}

/// The `robustness` kind.
pub struct Robustness;

/// Params of `robustness`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustnessParams {
    /// The sweep's name, for titles.
    pub sweep: String,
    /// The members' grid points, in grid order (`${experiments.NAME.points}`).
    pub points: Vec<BTreeMap<String, Value>>,
    /// The grid key that names a member in the lists of those missing (e.g. `seed`).
    pub key: String,
    /// What the sweep varies and why, one paragraph for the report.
    #[serde(default)]
    pub about: String,
    pub criteria: Vec<Criterion>,
}

/// One criterion's count over the members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriterionCount {
    pub criterion: Criterion,
    /// Members that have every metric, and those meeting the criterion among them.
    pub members: usize,
    pub passing: usize,
    /// The Wilson interval of `passing / members`.
    pub lo: f64,
    pub hi: f64,
    /// The `key` value of each member that misses it.
    pub missing: Vec<String>,
}

/// The `summary` output of `robustness`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobustnessSummary {
    pub sweep: String,
    pub key: String,
    pub counts: Vec<CriterionCount>,
}

impl Stage for Robustness {
    type Params = RobustnessParams;
    const NAME: &'static str = "robustness";
    const VERSION: u32 = 1;
    const DOC: &'static str = "a sweep's members against criteria on their metrics: members meeting each, with 95 % Wilson intervals, and those missing";
    const INPUTS: &'static [InputSpec] = &[InputSpec::many(
        "metrics",
        "the members' metrics of one or more stages: a list of experiments.SWEEP.STAGE.metrics, each in grid order",
    )];
    const OUTPUTS: &'static [OutputSpec] = &table_outputs(
        (
            "robustness.md",
            "members meeting each criterion with intervals, and every member's values",
        ),
        ("robustness.csv", "one row per criterion"),
        ("robustness.json", "the counts as JSON"),
    );

    fn run(&self, p: RobustnessParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let items: Vec<BTreeMap<String, f64>> = ctx.inputs_json("metrics")?;
        let members = merge_members(&items, p.points.len())?;
        let summary = count(&p, &members);
        let (md, csv) = render(&p, &members, &summary).map_err(StageError::from_display)?;
        output_tables(ctx, md, csv, &summary)
    }
}

/// The items of the `metrics` input (each stage's members in turn, grid order) merged into
/// one map per member; a metric recorded by two stages is an error.
pub fn merge_members(
    items: &[BTreeMap<String, f64>],
    members: usize,
) -> Result<Vec<BTreeMap<String, f64>>, StageError> {
    if members == 0 || !items.len().is_multiple_of(members) {
        return Err(StageError::new(format!(
            "input `metrics` has {} items, not a multiple of the sweep's {members} members; wire a list of experiments.SWEEP.STAGE.metrics",
            items.len()
        )));
    }
    let mut merged = vec![BTreeMap::new(); members];
    for (i, item) in items.iter().enumerate() {
        let m = &mut merged[i % members];
        for (k, v) in item {
            if m.insert(k.clone(), *v).is_some() {
                return Err(StageError::new(format!(
                    "metric `{k}` is recorded by two of the stages wired to `metrics`"
                )));
            }
        }
    }
    Ok(merged)
}

fn member_name(point: &BTreeMap<String, Value>, key: &str) -> String {
    match point.get(key) {
        Some(Value::String(s)) => s.clone(),
        Some(v) => v.to_string(),
        None => "?".to_string(),
    }
}

/// Every criterion counted over the members.
pub fn count(p: &RobustnessParams, members: &[BTreeMap<String, f64>]) -> RobustnessSummary {
    let counts = p
        .criteria
        .iter()
        .map(|c| {
            let (mut n, mut passing, mut missing) = (0, 0, Vec::new());
            for (point, m) in p.points.iter().zip(members) {
                if let Some(ok) = c.holds(m) {
                    n += 1;
                    passing += usize::from(ok);
                    if !ok {
                        missing.push(member_name(point, &p.key));
                    }
                }
            }
            let i = wilson(passing, n);
            CriterionCount {
                criterion: c.clone(),
                members: n,
                passing,
                lo: i.map_or(0.0, |i| i.lo),
                hi: i.map_or(1.0, |i| i.hi),
                missing,
            }
        })
        .collect();
    RobustnessSummary {
        sweep: p.sweep.clone(),
        key: p.key.clone(),
        counts,
    }
}

fn render(
    p: &RobustnessParams,
    members: &[BTreeMap<String, f64>],
    s: &RobustnessSummary,
) -> Result<(String, String), figures::FigureError> {
    let mut counts = Table::new(["criterion", "members meeting it", "missing"]).with_align(&[
        Align::Left,
        Align::Right,
        Align::Left,
    ])?;
    let mut csv = Table::new(["criterion", "members", "passing", "lo", "hi", "missing"]);
    for c in &s.counts {
        counts.push_row([
            c.criterion.label.clone(),
            count_with_interval(c.passing, c.members),
            if c.missing.is_empty() {
                "–".to_string()
            } else {
                format!("{} {}", p.key, c.missing.join(", "))
            },
        ])?;
        csv.push_row([
            c.criterion.label.clone(),
            c.members.to_string(),
            c.passing.to_string(),
            c.lo.to_string(),
            c.hi.to_string(),
            c.missing.join(" "),
        ])?;
    }
    let mut metrics: Vec<&String> = p.criteria.iter().flat_map(|c| &c.metrics).collect();
    metrics.dedup();
    let mut headers = vec![p.key.clone()];
    headers.extend(metrics.iter().map(|m| m.to_string()));
    let align: Vec<Align> = headers.iter().map(|_| Align::Right).collect();
    let mut every = Table::new(headers).with_align(&align)?;
    for (point, m) in p.points.iter().zip(members) {
        let mut row = vec![member_name(point, &p.key)];
        row.extend(
            metrics
                .iter()
                .map(|k| m.get(*k).map_or("–".to_string(), |v| format_fixed(*v, 3))),
        );
        every.push_row(row)?;
    }
    let mut md = format!("# Robustness over the sweep `{}`\n\n", p.sweep);
    if !p.about.is_empty() {
        md.push_str(p.about.trim());
        md.push_str("\n\n");
    }
    md.push_str(&counts.to_markdown());
    md.push_str("\nEvery member's values:\n\n");
    md.push_str(&every.to_markdown());
    Ok((md, csv.to_csv()))
}

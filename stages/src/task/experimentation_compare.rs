//! `experimentation_compare`: the count model (`experimentation_run`) beside experimentation
//! through the affordance network (`experimentation_network_run`), per inaccuracy level:
//! value loss and states correct before acting and after the last episode, the paired change
//! with its 95 % t interval, and the runs with every state correct with Wilson intervals.
//! The verdicts (where acting helps, where it hurts) are computed from those intervals.
//! The two variants' levels are not the same perturbation (the count model mixes outcome
//! distributions, the network misperceives trials), so the initial model error is shown
//! beside every row.

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::format_fixed;
use figures::{Align, LegendPosition, LineChart, Marker, Point, Series, SpreadStyle, Table};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use super::experimentation::{LevelCurve, RunResult, level_curve, loss_verdict};
use super::experimentation_network::NetworkRunResult;
use crate::interval::{t_interval, wilson};
use crate::outputs::{figure_outputs, joined, output_figure, output_tables, table_outputs};

pub struct ExperimentationCompare;

/// `experimentation_compare` has no params.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompareParams {}

/// One variant's levels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    pub name: String,
    pub episodes: usize,
    pub levels: Vec<LevelCurve>,
    /// Per level: mean perceived trials added per run (0 for the count model).
    pub trials_added: Vec<f64>,
}

/// `experimentation_compare`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareSummary {
    pub variants: Vec<Variant>,
    pub extract_every: usize,
}

impl Stage for ExperimentationCompare {
    type Params = CompareParams;
    const NAME: &'static str = "experimentation_compare";
    const VERSION: u32 = 1;
    const DOC: &'static str = "count-model and network experimentation runs -> before/after acting per level, side by side, with 95 % intervals";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::many(
            "counts",
            "every experimentation_run result (the count model)",
        ),
        InputSpec::many(
            "network",
            "every experimentation_network_run result (through the affordance network)",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 7>(&[
        &table_outputs(
            (
                "compare.md",
                "per level and variant: value loss, states correct and runs all correct before and after acting",
            ),
            (
                "compare.csv",
                "variant,level,episode,mean_correct,all_correct,mean_value_loss",
            ),
            ("compare.json", "both variants' averaged curves per level"),
        ),
        &figure_outputs(
            ["loss_svg", "loss_png"],
            ["compare_loss.svg", "compare_loss.png"],
            "value loss before and after acting against the level, both variants, 95 % t error bars",
        ),
        &figure_outputs(
            ["correct_svg", "correct_png"],
            ["compare_correct.svg", "compare_correct.png"],
            "mean states correct before and after acting against the level, both variants, 95 % t error bars",
        ),
    ]);

    fn run(&self, _p: CompareParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let counts: Vec<RunResult> = ctx.inputs_json("counts")?;
        let network: Vec<NetworkRunResult> = ctx.inputs_json("network")?;
        let extract_every = network.first().map_or(1, |r| r.extract_every);
        let trials: Vec<(f64, f64)> = network
            .iter()
            .map(|r| (r.run.level, r.trials_added as f64))
            .collect();
        let network_runs: Vec<RunResult> = network.into_iter().map(|r| r.run).collect();
        let summary = CompareSummary {
            variants: vec![
                variant("count model", &counts, &[])?,
                variant("affordance network", &network_runs, &trials)?,
            ],
            extract_every,
        };
        for v in &summary.variants {
            let key = if v.name == "count model" {
                "counts"
            } else {
                "network"
            };
            for l in &v.levels {
                let at = format!("{key}_l{}", (l.level * 100.0).round() as i64);
                ctx.metric(&format!("{at}_loss_change"), l.mean_loss_change);
                ctx.metric(&format!("{at}_loss_after"), l.mean_value_loss[v.episodes]);
            }
        }
        let fig =
            |e: figures::FigureError| StageError::new(format!("experimentation_compare: {e}"));
        let (md, csv) = tables(&summary).map_err(fig)?;
        output_tables(ctx, md, csv, &summary)?;
        for (name, chart) in [
            ("loss", chart(&summary, false)),
            ("correct", chart(&summary, true)),
        ] {
            let (svg, png) = (format!("{name}_svg"), format!("{name}_png"));
            output_figure(ctx, &svg, &png, &chart, (1080, 720), fig)?;
        }
        Ok(())
    }
}

/// One variant's runs grouped by level (sorted), each averaged per episode.
fn variant(name: &str, runs: &[RunResult], trials: &[(f64, f64)]) -> Result<Variant, StageError> {
    let Some(first) = runs.first() else {
        return Err(StageError::new(format!("no {name} runs")));
    };
    let episodes = first.correct.len().saturating_sub(1);
    if let Some(r) = runs.iter().find(|r| r.correct.len() != episodes + 1) {
        return Err(StageError::new(format!(
            "{name}: the run at level {} repetition {} has {} episodes, the first {episodes}",
            r.level,
            r.repetition,
            r.correct.len().saturating_sub(1)
        )));
    }
    let mut by_level: BTreeMap<u64, Vec<&RunResult>> = BTreeMap::new();
    for r in runs {
        by_level.entry(r.level.to_bits()).or_default().push(r);
    }
    let mut levels: Vec<LevelCurve> = by_level
        .values()
        .map(|rs| level_curve(rs, episodes))
        .collect();
    levels.sort_by(|a, b| a.level.total_cmp(&b.level));
    let trials_added = levels
        .iter()
        .map(|l| {
            let at: Vec<f64> = trials
                .iter()
                .filter(|(level, _)| *level == l.level)
                .map(|&(_, t)| t)
                .collect();
            at.iter().sum::<f64>() / at.len().max(1) as f64
        })
        .collect();
    Ok(Variant {
        name: name.to_string(),
        episodes,
        levels,
        trials_added,
    })
}

fn all_correct(l: &LevelCurve, k: usize) -> usize {
    (l.all_correct[k] * l.runs as f64).round() as usize
}

fn tables(s: &CompareSummary) -> Result<(String, String), figures::FigureError> {
    let mut csv = Table::new([
        "variant",
        "level",
        "episode",
        "mean_correct",
        "all_correct",
        "mean_value_loss",
    ]);
    for v in &s.variants {
        for l in &v.levels {
            for k in 0..=v.episodes {
                csv.push_row([
                    v.name.clone(),
                    l.level.to_string(),
                    k.to_string(),
                    l.mean_correct[k].to_string(),
                    l.all_correct[k].to_string(),
                    l.mean_value_loss[k].to_string(),
                ])?;
            }
        }
    }
    let headers = [
        "variant",
        "level",
        "model error",
        "value loss before",
        "value loss after",
        "paired change",
        "states correct before → after",
        "runs all correct before → after",
    ];
    let mut align = vec![Align::Right; headers.len()];
    align[0] = Align::Left;
    let mut md = Table::new(headers).with_align(&align)?;
    for v in &s.variants {
        let last = v.episodes;
        for l in &v.levels {
            let t = |mean: &[f64], sd: &[f64], k: usize, digits: usize| {
                let ci = t_interval(mean[k], sd[k], l.runs)
                    .map_or_else(String::new, |i| format!(" {}", i.brackets(1.0, digits)));
                format!("{}{ci}", format_fixed(mean[k], digits))
            };
            let share = |k: usize| {
                let n = all_correct(l, k);
                let ci = wilson(n, l.runs)
                    .map_or_else(String::new, |i| format!(" {}", i.brackets(100.0, 0)));
                format!("{n}/{}{ci} %", l.runs)
            };
            let change = t_interval(l.mean_loss_change, l.sd_loss_change, l.runs)
                .map_or_else(String::new, |i| format!(" {}", i.brackets(1.0, 3)));
            md.push_row([
                v.name.clone(),
                l.level.to_string(),
                format_fixed(l.mean_model_error, 2),
                t(&l.mean_value_loss, &l.sd_value_loss, 0, 3),
                t(&l.mean_value_loss, &l.sd_value_loss, last, 3),
                format!("{}{change}", format_fixed(l.mean_loss_change, 3)),
                format!(
                    "{} → {}",
                    t(&l.mean_correct, &l.sd_correct, 0, 2),
                    t(&l.mean_correct, &l.sd_correct, last, 2)
                ),
                format!("{} → {}", share(0), share(last)),
            ])?;
        }
    }
    let episodes = s.variants.first().map_or(0, |v| v.episodes);
    let mut text = format!(
        "# Experimentation through the affordance network, beside the count model\n\n\
         **Beyond what the paper reports.** The count model (section above) keeps the \
         task model's transitions as Dirichlet counts per state and action. Through the \
         network, the paper's mechanism: the robot's network misperceived the given \
         fraction (**level**) of its own trials, every effect of such a trial replaced by \
         a random state (0: the learned network; 1: effects that tell nothing), and its \
         task model is extracted from it. Acting, each action on an object gives a trial \
         (the action, the object's features and effects drawn from the learned network \
         that agree with the outcome the world produced); after every {every} episode(s) \
         the trials are added to the network's counts (the online update), the task model \
         is extracted again (QP projection) and the policy replanned with the learned \
         reward. Both act in the same true world, with the same ε, episode length and \
         {episodes} episodes, and the same 20 repetitions per level; the levels are not the \
         same perturbation, so compare them by their model error (largest |P_robot − \
         P_true|, mean over runs).\n\n",
        every = s.extract_every,
    );
    text.push_str(&md.to_markdown());
    text.push_str(
        "\nIn brackets: 95 % intervals over the runs (Student's t for means and for the \
         paired change after − before, Wilson for the runs with every state correct).\n\n",
    );
    text.push_str(&verdicts(s));
    text.push_str(
        "\nWhy the two differ (from how each learns, not from these numbers): the network \
         pools every trial of one primitive on one kind of object, whatever the state, and \
         its prior is the trials it was learned from (a share of them misperceived), while \
         the count model keeps one row per state and action worth a few pseudo-observations. \
         So a handful of unlucky transitions can swing a count-model row, and with it the \
         policy, but not the network, which is also corrected only as fast as its perceived \
         trials outweigh the misperceived ones; and the network, which knows no state, \
         cannot learn the true world's quirk (an outcome that depends on the other slot), \
         which a count-model row can.\n",
    );
    Ok((text, csv.to_csv()))
}

/// One sentence per level and variant, from the intervals.
fn verdicts(s: &CompareSummary) -> String {
    let mut out = String::from("What acting did (computed from the table):\n\n");
    for v in &s.variants {
        for (l, trials) in v.levels.iter().zip(&v.trials_added) {
            let last = v.episodes;
            let (before, after) = (all_correct(l, 0), all_correct(l, last));
            let runs = match (wilson(before, l.runs), wilson(after, l.runs)) {
                (Some(b), Some(a)) if a.lo > b.hi => "more runs with every state correct",
                (Some(b), Some(a)) if a.hi < b.lo => "fewer runs with every state correct",
                _ => "no significant change in the runs with every state correct",
            };
            let added = if v.name == "count model" {
                String::new()
            } else {
                format!(" ({} trials added per run)", format_fixed(*trials, 0))
            };
            out.push_str(&format!(
                "- {}, level {}{added}: acting {} the value loss ({} → {}); {runs} ({before}/{} → {after}/{}); it ended worse in {}/{} runs and better in {}/{}.\n",
                v.name,
                l.level,
                loss_verdict(l),
                format_fixed(l.mean_value_loss[0], 3),
                format_fixed(l.mean_value_loss[last], 3),
                l.runs,
                l.runs,
                l.runs_loss_worse,
                l.runs,
                l.runs_loss_better,
                l.runs,
            ));
        }
    }
    out
}

/// Before and after acting against the level, one series per variant and moment.
fn chart(s: &CompareSummary, correct: bool) -> LineChart {
    let (title, y) = if correct {
        (
            "Experimentation: states correct (mean over runs, 95 % t)",
            "states correct (of the scored states)",
        )
    } else {
        (
            "Experimentation: value loss (mean over runs, 95 % t)",
            "value lost against the optimal policy, per state",
        )
    };
    let mut c = LineChart::new(title, "inaccuracy level", y);
    c.legend = if correct {
        LegendPosition::LowerLeft
    } else {
        LegendPosition::UpperLeft
    };
    let markers = [
        Marker::Circle,
        Marker::Square,
        Marker::Triangle,
        Marker::Diamond,
    ];
    let mut i = 0;
    for v in &s.variants {
        for (moment, k) in [("before acting", 0), ("after the last episode", v.episodes)] {
            let points = v
                .levels
                .iter()
                .map(|l| {
                    let (mean, sd) = if correct {
                        (l.mean_correct[k], l.sd_correct[k])
                    } else {
                        (l.mean_value_loss[k], l.sd_value_loss[k])
                    };
                    match t_interval(mean, sd, l.runs) {
                        Some(t) => Point::with_sd(l.level, mean, t.half_width()),
                        None => Point::new(l.level, mean),
                    }
                })
                .collect();
            c = c.with_series(
                Series::new(format!("{}, {moment}", v.name), points)
                    .spread(SpreadStyle::ErrorBars)
                    .marker(markers[i % markers.len()]),
            );
            i += 1;
        }
    }
    c
}

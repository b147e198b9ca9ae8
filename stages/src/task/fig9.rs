//! `fig9_trial` and `fig9`: the paper's Fig. 9, sensitivity of the learned policy to action
//! recognition errors (protocol in docs/modelling.md). A trial demonstrates three random
//! optimal deterministic policies over the states of the ground-truth sets (45 pairs for the
//! recycling game), replaces each action with probability `error_rate` by another one, learns
//! by BIRL and scores the fraction of states whose greedy action is outside the ground-truth
//! set. The replacement follows `error_model`: `uniform` (any of the other actions, the
//! default) or `confusion` (a primitive the recognition stage's own external-view confusion
//! matrix confuses it with, on the same slot). `fig9` gathers every trial into mean and
//! spread per error rate, a table and the plot with the paper's statement marked.

use engine::ParamError;
use std::collections::BTreeMap;

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{
    Align, Annotation, LineChart, Marker, Point, Series, SpreadStyle, Table, format_fixed,
};
use serde::{Deserialize, Serialize};

use super::common::{LearningInputs, birl_params, learn_shared};
use super::confusion::RecognitionConfusion;
use super::paper::{PaperResults, paper_input};
use crate::outputs::joined;
use crate::outputs::{described_figure_outputs, output_figure};
use taskmodel::ErrorModel;

pub struct Fig9Trial;

birl_params! {
    pub struct Fig9TrialParams {
        /// Probability that a demonstrated action is replaced by another one.
        pub error_rate: f64,
        /// Trial number (a label: the randomness comes from the instance's seed).
        pub trial: usize,
        /// Optimal deterministic policies demonstrated per trial.
        #[serde(default = "default_policies")]
        pub policies: usize,
        ..BirlSettings,
        /// How an erroneous action is chosen (default `uniform`).
        #[serde(default)]
        pub error_model: ErrorModelKind,
        /// With `confusion`: the evidence whose external-view confusion rows are used (default
        /// `effects_and_object`, the pipeline's primary recognition).
        #[serde(default = "default_confusion_evidence")]
        pub confusion_evidence: String,
    }
}

fn default_policies() -> usize {
    3
}
fn default_confusion_evidence() -> String {
    "effects_and_object".into()
}

/// Fig. 9's error models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorModelKind {
    /// Any of the other actions, uniformly (it may change the slot).
    #[default]
    Uniform,
    /// Drawn from the recognition stage's confusion matrix, on the same slot.
    Confusion,
}

impl ErrorModelKind {
    pub fn is_uniform(&self) -> bool {
        *self == ErrorModelKind::Uniform
    }
    pub fn name(self) -> &'static str {
        match self {
            ErrorModelKind::Uniform => "uniform",
            ErrorModelKind::Confusion => "confusion",
        }
    }
}

/// What one trial found (`fig9_trial`'s output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialResult {
    /// Absent for `uniform` (the files of the default protocol are unchanged by its
    /// introduction).
    #[serde(default, skip_serializing_if = "ErrorModelKind::is_uniform")]
    pub error_model: ErrorModelKind,
    pub error_rate: f64,
    pub trial: usize,
    pub pairs: usize,
    /// Pairs whose action was replaced.
    pub recognition_errors: usize,
    /// Scored states (those with a ground-truth set) and those learned wrong.
    pub states: usize,
    pub wrong: usize,
    /// `wrong / states`.
    pub wrong_fraction: f64,
    /// Names of the wrongly learned states.
    pub wrong_states: Vec<String>,
}

impl Stage for Fig9Trial {
    type Params = Fig9TrialParams;
    const NAME: &'static str = "fig9_trial";
    const VERSION: u32 = 1;
    const DOC: &'static str = "one Fig. 9 trial: noisy pairs from random optimal policies, BIRL, fraction of wrong actions";
    const INPUTS: &'static [InputSpec] = &joined::<_, 4>(&[
        &LearningInputs::specs(
            "demonstration table; its ground-truth column gives the optimal sets",
        ),
        &[InputSpec::optional(
            "confusion",
            "the recognition stage's confusion.csv (recognition.confusion), for error_model: confusion",
        )],
    ]);
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "result",
        "trial.json",
        "error rate, trial, recognition errors injected, states learned wrong",
    )];

    fn validate(&self, p: &Fig9TrialParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::probability(&mut e, "error_rate", p.error_rate);
        crate::limits::repetitions(&mut e, "policies", p.policies, "demonstrated policies");
        e.extend(p.birl().validate(1, None));
        e
    }

    fn run(&self, p: Fig9TrialParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let task = &inputs.task;
        let mdp = inputs.mdp(&settings)?;
        let truth = inputs.demos.optimal_sets();
        let weights = match (p.error_model, ctx.has_input("confusion")) {
            (ErrorModelKind::Uniform, false) => None,
            (ErrorModelKind::Confusion, true) => Some(
                RecognitionConfusion::from_csv(
                    ctx.input_text("confusion")?,
                    "external_view",
                    &p.confusion_evidence,
                )
                .and_then(|c| c.task_weights(task))
                .map_err(|e| ctx.input_error("confusion", e))?,
            ),
            (ErrorModelKind::Confusion, false) => {
                return Err(StageError::new(
                    "param `error_model` is confusion but input `confusion` (recognition.confusion) is not connected",
                ));
            }
            (ErrorModelKind::Uniform, true) => {
                return Err(StageError::new(
                    "input `confusion` is connected but param `error_model` is uniform; set `error_model: confusion` or disconnect it",
                ));
            }
        };
        let model = match &weights {
            Some(w) => ErrorModel::Weighted(w),
            None => ErrorModel::Uniform,
        };
        let mut rng = ctx.rng();
        let noisy = truth
            .noisy_demonstration_with(
                p.policies,
                p.error_rate,
                task.actions().len(),
                model,
                &mut rng,
            )
            .map_err(|e| StageError::new(format!("param: {e}")))?;
        let pairs: Vec<(usize, usize)> = noisy.iter().map(|q| (q.state, q.action)).collect();
        let learned = learn_shared(ctx, &mdp, &pairs, &settings, 0.0, &mut rng)?;
        let score = truth
            .score(&learned.policy)
            .map_err(|e| StageError::new(format!("scoring: {e}")))?;
        let result = TrialResult {
            error_model: p.error_model,
            error_rate: p.error_rate,
            trial: p.trial,
            pairs: pairs.len(),
            recognition_errors: noisy.iter().filter(|q| q.is_error()).count(),
            states: score.total,
            wrong: score.wrong_states.len(),
            wrong_fraction: score.fraction_wrong(),
            wrong_states: score
                .wrong_states
                .iter()
                .map(|&x| task.state_name(x))
                .collect(),
        };
        ctx.metric("wrong_fraction", result.wrong_fraction);
        ctx.output_json("result", &result)
    }
}

/// Mean and spread of the percentage of wrong actions at one error rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateSummary {
    pub error_rate: f64,
    pub trials: usize,
    /// Percent of wrong actions: mean, sample standard deviation, quartiles, extremes.
    pub mean: f64,
    pub sd: f64,
    pub min: f64,
    pub q1: f64,
    pub median: f64,
    pub q3: f64,
    pub max: f64,
    /// Fraction of trials whose learned policy is optimal in every state.
    pub perfect_fraction: f64,
    /// Mean fraction of pairs whose action was replaced (the realised error rate).
    pub realised_error_rate: f64,
}

/// Linear-interpolation quantile (type 7) of sorted data.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Summaries per error rate (ascending), from trial results in any order; sums run in the
/// given order of the trials.
pub fn summarize(trials: &[TrialResult]) -> Vec<RateSummary> {
    // Error rates are exact param values, so their bit patterns group them.
    let mut by_rate: BTreeMap<u64, Vec<&TrialResult>> = BTreeMap::new();
    for t in trials {
        by_rate.entry(t.error_rate.to_bits()).or_default().push(t);
    }
    let mut out: Vec<RateSummary> = by_rate
        .values()
        .map(|ts| {
            let n = ts.len();
            let mut pct: Vec<f64> = ts.iter().map(|t| 100.0 * t.wrong_fraction).collect();
            let mean = pct.iter().sum::<f64>() / n as f64;
            let var = if n > 1 {
                pct.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64
            } else {
                0.0
            };
            pct.sort_by(f64::total_cmp);
            let realised = ts
                .iter()
                .map(|t| t.recognition_errors as f64 / t.pairs.max(1) as f64)
                .sum::<f64>()
                / n as f64;
            RateSummary {
                error_rate: ts[0].error_rate,
                trials: n,
                mean,
                sd: libm::sqrt(var),
                min: pct[0],
                q1: quantile(&pct, 0.25),
                median: quantile(&pct, 0.5),
                q3: quantile(&pct, 0.75),
                max: pct[n - 1],
                perfect_fraction: ts.iter().filter(|t| t.wrong == 0).count() as f64 / n as f64,
                realised_error_rate: realised,
            }
        })
        .collect();
    out.sort_by(|a, b| a.error_rate.total_cmp(&b.error_rate));
    out
}

pub struct Fig9;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fig9Params {
    /// Target: mean wrong actions (percent) at every error rate up to `target_max_rate`.
    #[serde(default = "default_target_percent")]
    pub target_percent: f64,
    #[serde(default = "default_target_max_rate")]
    pub target_max_rate: f64,
}

fn default_target_percent() -> f64 {
    2.0
}
fn default_target_max_rate() -> f64 {
    0.15
}

/// `fig9`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig9Summary {
    pub rates: Vec<RateSummary>,
    pub trials: usize,
    pub target_percent: f64,
    pub target_max_rate: f64,
    /// Whether the mean is within the target at every rate up to `target_max_rate`.
    pub target_met: bool,
    /// Largest mean (percent) over the rates up to `target_max_rate`.
    pub worst_mean_within: f64,
}

impl Stage for Fig9 {
    type Params = Fig9Params;
    const NAME: &'static str = "fig9";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Fig. 9: every trial -> mean and spread of wrong actions per error rate, table, plot with the paper's statement";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::many("trials", "every fig9_trial result (the matrix stage)"),
        paper_input(
            "the paper's reported figures (datasets/paper/results.yaml): statement and reference curve",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 5>(&[
        &[
            OutputSpec::published(
                "csv",
                "fig9.csv",
                "per error rate: trials, mean, sd, quartiles, extremes of the percentage of wrong actions",
            ),
            OutputSpec::published(
                "markdown",
                "fig9.md",
                "the same as a table, the paper's statement and the target check",
            ),
            OutputSpec::published(
                "summary",
                "fig9.json",
                "the per-rate summaries and the target check",
            ),
        ],
        &described_figure_outputs(
            ["svg", "png"],
            ["fig9.svg", "fig9.png"],
            [
                "the plot: mean ± standard error per error rate, the paper's statement marked",
                "the same plot as PNG (1440 x 960)",
            ],
        ),
    ]);

    fn validate(&self, p: &Fig9Params) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::probability(&mut e, "target_max_rate", p.target_max_rate);
        e
    }

    fn run(&self, p: Fig9Params, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let trials: Vec<TrialResult> = ctx.inputs_json("trials")?;
        if trials.is_empty() {
            return Err(StageError::new("input `trials` holds no trial results"));
        }
        let paper = PaperResults::read_input(ctx)?;
        let rates = summarize(&trials);
        let within: Vec<&RateSummary> = rates
            .iter()
            .filter(|r| r.error_rate <= p.target_max_rate + 1e-12)
            .collect();
        let worst = within.iter().map(|r| r.mean).fold(0.0, f64::max);
        let summary = Fig9Summary {
            trials: trials.len(),
            target_percent: p.target_percent,
            target_max_rate: p.target_max_rate,
            target_met: !within.is_empty() && worst <= p.target_percent,
            worst_mean_within: worst,
            rates,
        };
        ctx.metric("worst_mean_within", worst);
        let fig = |e: figures::FigureError| StageError::new(format!("Fig. 9: {e}"));
        let chart = chart(&summary, paper.as_ref());
        let (md, csv) = tables(&summary, paper.as_ref())?;
        ctx.output("csv", csv.into_bytes())?;
        ctx.output("markdown", md.into_bytes())?;
        ctx.output_json("summary", &summary)?;
        output_figure(ctx, "svg", "png", &chart, (1440, 960), fig)
    }
}

fn chart(s: &Fig9Summary, paper: Option<&PaperResults>) -> LineChart {
    // The band is the standard error of the mean (the sd over trials is in the table; a
    // ±sd band would run below 0 %).
    let points: Vec<Point> = s
        .rates
        .iter()
        .map(|r| {
            Point::with_sd(
                100.0 * r.error_rate,
                r.mean,
                r.sd / (r.trials as f64).sqrt(),
            )
        })
        .collect();
    let per_rate = s.rates.first().map_or(0, |r| r.trials);
    let top = s
        .rates
        .iter()
        .map(|r| r.mean + r.sd / (r.trials as f64).sqrt())
        .chain(paper.iter().flat_map(|p| {
            p.fig9
                .prototype
                .points
                .iter()
                .map(|q| q.wrong_actions_percent)
        }))
        .fold(2.0, f64::max);
    let mut c = LineChart::new(
        "Fig. 9: wrong actions in the learned policy vs. recognition errors",
        "action recognition error rate (%)",
        "wrong actions in the learned policy (%)",
    )
    .y_range(0.0, (1.3 * top).ceil())
    .with_series(
        Series::new(
            format!("this run: mean ± standard error, {per_rate} trials per rate"),
            points,
        )
        .spread(SpreadStyle::Band)
        .marker(Marker::Circle),
    );
    if let Some(p) = paper {
        let f = &p.fig9;
        c = c.with_annotation(Annotation::Region {
            x: (0.0, 100.0 * f.max_error_rate),
            y: (0.0, f.wrong_actions_percent),
            label: format!(
                "paper: ≈ {} % wrong at ≤ {} % errors",
                f.wrong_actions_percent,
                100.0 * f.max_error_rate
            ),
        });
        let proto: Vec<(f64, f64)> = f
            .prototype
            .points
            .iter()
            .map(|q| (100.0 * q.error_rate, q.wrong_actions_percent))
            .collect();
        c = c.with_series(
            Series::from_xy(
                "reference: an independent numpy run of this protocol (η 5), not the paper's data",
                &proto,
            )
            .marker(Marker::Square)
            .line(figures::LineStyle::Dashed)
            .spread(SpreadStyle::None),
        );
    }
    c
}

fn tables(s: &Fig9Summary, paper: Option<&PaperResults>) -> Result<(String, String), StageError> {
    let fig = |e: figures::FigureError| StageError::new(format!("Fig. 9 table: {e}"));
    let mut csv = Table::new([
        "error_rate",
        "trials",
        "mean_percent",
        "sd_percent",
        "min_percent",
        "q1_percent",
        "median_percent",
        "q3_percent",
        "max_percent",
        "perfect_fraction",
        "realised_error_rate",
    ]);
    let mut headers = vec![
        "error rate",
        "trials",
        "mean %",
        "sd %",
        "min",
        "q1",
        "median",
        "q3",
        "max",
        "perfect trials",
    ];
    if paper.is_some() {
        headers.push("independent numpy run, mean %");
    }
    let mut align = vec![Align::Right; headers.len()];
    align[0] = Align::Left;
    let mut md = Table::new(headers).with_align(&align).map_err(fig)?;
    for r in &s.rates {
        csv.push_row([
            r.error_rate.to_string(),
            r.trials.to_string(),
            r.mean.to_string(),
            r.sd.to_string(),
            r.min.to_string(),
            r.q1.to_string(),
            r.median.to_string(),
            r.q3.to_string(),
            r.max.to_string(),
            r.perfect_fraction.to_string(),
            r.realised_error_rate.to_string(),
        ])
        .map_err(fig)?;
        let mut row = vec![
            format!("{} %", format_fixed(100.0 * r.error_rate, 0)),
            r.trials.to_string(),
            format_fixed(r.mean, 2),
            format_fixed(r.sd, 2),
            format_fixed(r.min, 1),
            format_fixed(r.q1, 1),
            format_fixed(r.median, 1),
            format_fixed(r.q3, 1),
            format_fixed(r.max, 1),
            format!("{} %", format_fixed(100.0 * r.perfect_fraction, 0)),
        ];
        if let Some(p) = paper {
            row.push(
                p.fig9
                    .prototype
                    .points
                    .iter()
                    .find(|q| (q.error_rate - r.error_rate).abs() < 1e-9)
                    .map(|q| format_fixed(q.wrong_actions_percent, 1))
                    .unwrap_or_else(|| "–".into()),
            );
        }
        md.push_row(row).map_err(fig)?;
    }
    let per_rate = s.rates.first().map_or(0, |r| r.trials);
    let mut text = format!(
        "# Fig. 9: sensitivity to action recognition errors\n\n\
         {} trials ({per_rate} per error rate). Percentage of the scored states whose learned \
         greedy action is outside the ground-truth set: mean, sample standard deviation, \
         quartiles and extremes over the trials; \"perfect trials\": learned policy optimal \
         in every state.\n\n",
        s.trials
    );
    text.push_str(&md.to_markdown());
    if let Some(p) = paper {
        text.push_str(&format!(
            "\nPaper ({}): \"{}\" ({} trials of {} pairs per rate).\n",
            p.fig9.source, p.fig9.statement, p.fig9.trials_per_rate, p.fig9.pairs_per_trial
        ));
    }
    text.push_str(&format!(
        "\nTarget: mean ≤ {} % at every error rate ≤ {} %: **{}** (largest mean there: {} %).\n",
        s.target_percent,
        format_fixed(100.0 * s.target_max_rate, 0),
        if s.target_met { "met" } else { "not met" },
        format_fixed(s.worst_mean_within, 2)
    ));
    Ok((text, csv.to_csv()))
}

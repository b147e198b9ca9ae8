//! `fig9_models`: Fig. 9 under both error models on one plot. The paper does not say how a
//! recognition error picks the wrong action; `uniform` (any of the other five actions, the
//! pipeline's Fig. 9) is the gentlest reading, since an error may even move the action to
//! the other slot, where it usually does nothing. `confusion` draws the wrong primitive from
//! the recognition stage's own external-view confusion matrix, on the same slot, which is
//! how a recogniser that watches effects errs. This stage sets the two curves side by side:
//! mean ± standard error per error rate, a table with both curves' numbers, and the paper's
//! statement.

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Annotation, LineChart, Marker, Point, Series, SpreadStyle, Table};
use figures::{LegendPosition, format_fixed};
use serde::{Deserialize, Serialize};

use super::fig9::{ErrorModelKind, RateSummary, TrialResult, summarize};
use super::paper::{PaperResults, paper_input};
use crate::outputs::{described_figure_outputs, joined, output_figure};

pub struct Fig9Models;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fig9ModelsParams {
    /// Rates up to this one are summarised in the headline (default 0.15, the paper's
    /// "small error rates").
    #[serde(default = "default_within")]
    pub within_rate: f64,
}

fn default_within() -> f64 {
    0.15
}

/// One error model's curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelCurve {
    pub error_model: ErrorModelKind,
    pub trials: usize,
    pub rates: Vec<RateSummary>,
    /// Largest mean (percent) over the rates up to `within_rate`.
    pub worst_mean_within: f64,
}

/// `fig9_models`' JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig9ModelsSummary {
    pub within_rate: f64,
    pub models: Vec<ModelCurve>,
}

impl Fig9ModelsSummary {
    pub fn model(&self, kind: ErrorModelKind) -> Option<&ModelCurve> {
        self.models.iter().find(|m| m.error_model == kind)
    }
}

const INPUTS: [(&str, ErrorModelKind); 2] = [
    ("uniform", ErrorModelKind::Uniform),
    ("confusion", ErrorModelKind::Confusion),
];

impl Stage for Fig9Models {
    type Params = Fig9ModelsParams;
    const NAME: &'static str = "fig9_models";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Fig. 9 under the uniform and the confusion error model: both curves on one plot and in one table";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::many("uniform", "fig9_trial results with error_model uniform"),
        InputSpec::many("confusion", "fig9_trial results with error_model confusion"),
        paper_input("the paper's reported figures (datasets/paper/results.yaml): its statement"),
    ];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 5>(&[
        &[
            OutputSpec::published(
                "csv",
                "fig9_models.csv",
                "per error model and rate: trials, mean, sd, standard error, perfect trials, realised error rate",
            ),
            OutputSpec::published(
                "markdown",
                "fig9_models.md",
                "both curves side by side, and what each error model is",
            ),
            OutputSpec::published(
                "summary",
                "fig9_models.json",
                "the per-rate summaries of both models",
            ),
        ],
        &described_figure_outputs(
            ["svg", "png"],
            ["fig9_models.svg", "fig9_models.png"],
            [
                "both curves (mean ± standard error) with the paper's statement",
                "the same plot as PNG (1440 x 960)",
            ],
        ),
    ]);

    fn run(&self, p: Fig9ModelsParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let mut models = Vec::new();
        for (name, kind) in INPUTS {
            let trials: Vec<TrialResult> = ctx.inputs_json(name)?;
            if trials.is_empty() {
                return Err(StageError::new(format!(
                    "input `{name}` holds no trial results"
                )));
            }
            if let Some(t) = trials.iter().find(|t| t.error_model != kind) {
                return Err(ctx.input_error(
                    name,
                    format!(
                        "trial {} at error rate {} used error model `{}`, expected `{}`",
                        t.trial,
                        t.error_rate,
                        t.error_model.name(),
                        kind.name()
                    ),
                ));
            }
            let rates = summarize(&trials);
            let worst = rates
                .iter()
                .filter(|r| r.error_rate <= p.within_rate + 1e-12)
                .map(|r| r.mean)
                .fold(0.0, f64::max);
            ctx.metric(&format!("{name}.worst_mean_within"), worst);
            models.push(ModelCurve {
                error_model: kind,
                trials: trials.len(),
                rates,
                worst_mean_within: worst,
            });
        }
        let paper = PaperResults::read_input(ctx)?;
        let summary = Fig9ModelsSummary {
            within_rate: p.within_rate,
            models,
        };
        let fig = |e: figures::FigureError| StageError::new(format!("Fig. 9 error models: {e}"));
        let chart = chart(&summary, paper.as_ref());
        let (md, csv) = tables(&summary, paper.as_ref()).map_err(fig)?;
        ctx.output("csv", csv.into_bytes())?;
        ctx.output("markdown", md.into_bytes())?;
        ctx.output_json("summary", &summary)?;
        output_figure(ctx, "svg", "png", &chart, (1440, 960), fig)
    }
}

fn standard_error(r: &RateSummary) -> f64 {
    r.sd / (r.trials as f64).sqrt()
}

fn label(kind: ErrorModelKind) -> &'static str {
    match kind {
        ErrorModelKind::Uniform => "uniform: any other action",
        ErrorModelKind::Confusion => "confusion: a confused primitive, same slot",
    }
}

fn chart(s: &Fig9ModelsSummary, paper: Option<&PaperResults>) -> LineChart {
    let top = s
        .models
        .iter()
        .flat_map(|m| m.rates.iter().map(|r| r.mean + standard_error(r)))
        .fold(2.0, f64::max);
    let mut c = LineChart::new(
        "Fig. 9 under two error models (mean ± standard error)",
        "action recognition error rate (%)",
        "wrong actions in the learned policy (%)",
    )
    .y_range(0.0, (1.2 * top).ceil());
    c.legend = LegendPosition::UpperLeft;
    for (m, marker) in s.models.iter().zip([Marker::Circle, Marker::Triangle]) {
        let points = m
            .rates
            .iter()
            .map(|r| Point::with_sd(100.0 * r.error_rate, r.mean, standard_error(r)))
            .collect();
        let per_rate = m.rates.first().map_or(0, |r| r.trials);
        c = c.with_series(
            Series::new(
                format!("{} ({per_rate} per rate)", label(m.error_model)),
                points,
            )
            .spread(SpreadStyle::Band)
            .marker(marker),
        );
    }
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
    }
    c
}

fn tables(
    s: &Fig9ModelsSummary,
    paper: Option<&PaperResults>,
) -> Result<(String, String), figures::FigureError> {
    let mut csv = Table::new([
        "error_model",
        "error_rate",
        "trials",
        "mean_percent",
        "sd_percent",
        "se_percent",
        "perfect_fraction",
        "realised_error_rate",
    ]);
    for m in &s.models {
        for r in &m.rates {
            csv.push_row([
                m.error_model.name().to_string(),
                r.error_rate.to_string(),
                r.trials.to_string(),
                r.mean.to_string(),
                r.sd.to_string(),
                standard_error(r).to_string(),
                r.perfect_fraction.to_string(),
                r.realised_error_rate.to_string(),
            ])?;
        }
    }
    let mut headers = vec!["error rate".to_string()];
    for m in &s.models {
        let n = m.error_model.name();
        let per_rate = m.rates.first().map_or(0, |r| r.trials);
        headers.push(format!("{n}: mean % ± s.e. ({per_rate} trials)"));
        headers.push(format!("{n}: perfect trials"));
    }
    let mut align = vec![Align::Right; headers.len()];
    align[0] = Align::Left;
    let mut md = Table::new(headers).with_align(&align)?;
    // Rates of the first model; a rate one model lacks shows "–".
    let rates: Vec<f64> = s
        .models
        .first()
        .map(|m| m.rates.iter().map(|r| r.error_rate).collect())
        .unwrap_or_default();
    for rate in rates {
        let mut row = vec![format!("{} %", format_fixed(100.0 * rate, 0))];
        for m in &s.models {
            match m.rates.iter().find(|r| r.error_rate == rate) {
                Some(r) => {
                    row.push(format!(
                        "{} ± {}",
                        format_fixed(r.mean, 2),
                        format_fixed(standard_error(r), 2)
                    ));
                    row.push(format!("{} %", format_fixed(100.0 * r.perfect_fraction, 0)));
                }
                None => row.extend(["–".to_string(), "–".to_string()]),
            }
        }
        md.push_row(row)?;
    }
    let mut text = String::from(
        "# Fig. 9 under two error models\n\n\
         The paper does not say how a recognition error chooses the wrong action. Both \
         curves use the same protocol (three random optimal policies, 45 pairs per trial, \
         BIRL, percentage of the 15 states learned wrong) and differ only in the \
         replacement:\n\n\
         - **uniform** (the pipeline's Fig. 9): any of the other 5 actions, so an error \
         may move the action to the other slot, where it often changes nothing;\n\
         - **confusion**: the demonstrated primitive is mistaken for one that the \
         recognition stage's external-view confusion matrix (effects and object) confuses \
         it with, in proportion to how often it did, on the same slot.\n\n",
    );
    text.push_str(&md.to_markdown());
    let within: Vec<String> = s
        .models
        .iter()
        .map(|m| {
            format!(
                "{} {} %",
                m.error_model.name(),
                format_fixed(m.worst_mean_within, 2)
            )
        })
        .collect();
    text.push_str(&format!(
        "\nLargest mean at error rates ≤ {} %: {}.\n",
        format_fixed(100.0 * s.within_rate, 0),
        within.join(", ")
    ));
    if let Some(p) = paper {
        text.push_str(&format!(
            "\nPaper ({}): \"{}\".\n",
            p.fig9.source, p.fig9.statement
        ));
    }
    Ok((text, csv.to_csv()))
}

//! `recognition_point` and `recognition_sensitivity`: how the external-view recognition
//! error depends on the viewpoint knobs that were set to land in the paper's 10–15 % band.
//!
//! The paper reports the error of a real demonstrator; this reproduction simulates one
//! (`robotworld::Viewpoint`), and the viewpoint's noise terms and the demonstrator's speed
//! in `datasets/world.yaml` were chosen by a search aiming at 12.5 %. So the band is
//! *calibrated*, not reproduced, and these stages say how much it depends on that choice:
//! `recognition_point` (a matrix item) recognises demonstrations seen through the default
//! viewpoint with its random terms scaled by `noise_scale` and the demonstrator's speed by
//! `speed_scale`; `recognition_sensitivity` gathers the points into a table and two charts
//! (error against each scale, the band shaded, the calibrated default marked).

use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Annotation, LegendPosition, LineChart, Marker, Point, Series, Table};
use figures::{SpreadStyle, format_fixed};
use serde::{Deserialize, Serialize};

use super::common::{figure_error, read_clusters, read_network, read_world};
use super::infer::{Affordances, RecognitionEvidence};
use super::recognition::external_view;
use crate::outputs::{figure_outputs, joined, output_figure, output_tables, table_outputs};

/// Params of `recognition_point`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointParams {
    /// Multiplies the viewpoint's random terms (default 1: the world's viewpoint).
    #[serde(default = "one")]
    pub noise_scale: f64,
    /// Multiplies the demonstrator's speed (default 1).
    #[serde(default = "one")]
    pub speed_scale: f64,
    /// Demonstrations per action (default 2000: sampling sd of an error near 12.5 % is 0.74
    /// points).
    #[serde(default = "default_per_action")]
    pub demonstrations_per_action: usize,
}

fn one() -> f64 {
    1.0
}
fn default_per_action() -> usize {
    2000
}

/// Errors of one evidence at one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvidenceErrors {
    pub evidence: String,
    /// Per demonstrated action, in the network's action order.
    pub actions: Vec<String>,
    pub errors: Vec<f64>,
    pub n: Vec<u64>,
    /// `counts[true][recognised]`.
    pub confusion: Vec<Vec<u64>>,
}

/// `recognition_point`'s output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecognitionPoint {
    pub noise_scale: f64,
    pub speed_scale: f64,
    pub demonstrations_per_action: usize,
    pub by_evidence: Vec<EvidenceErrors>,
}

/// The stage kind of one point.
pub struct RecognitionPointStage;

impl Stage for RecognitionPointStage {
    type Params = PointParams;
    const NAME: &'static str = "recognition_point";
    const VERSION: u32 = 1;
    const DOC: &'static str = "external-view recognition error with the viewpoint's noise and the demonstrator's speed scaled";
    const INPUTS: &'static [InputSpec] = &[
        super::common::NETWORK_INPUT,
        super::common::OWN_CLUSTERS_INPUT,
        InputSpec::one(
            "world",
            "world declaration with the viewpoint section (datasets/world.yaml)",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "point",
        "point.json",
        "the scales, and per evidence the error, count and confusion row of every action",
    )];

    fn validate(&self, p: &PointParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        if !(p.noise_scale.is_finite() && p.noise_scale >= 0.0) {
            e.push(ParamError::new(
                "noise_scale",
                format!("{}: expected a finite number >= 0", p.noise_scale),
            ));
        }
        crate::limits::positive(&mut e, "speed_scale", p.speed_scale);
        crate::limits::repetitions(
            &mut e,
            "demonstrations_per_action",
            p.demonstrations_per_action,
            "simulated demonstrations per action",
        );
        e
    }

    fn run(&self, p: PointParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        for (name, v) in [
            ("noise_scale", p.noise_scale),
            ("speed_scale", p.speed_scale),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(StageError::new(format!(
                    "param `{name}` = {v}: expected a finite factor >= 0"
                )));
            }
        }
        if p.speed_scale == 0.0 {
            return Err(StageError::new(
                "param `speed_scale` = 0: a demonstrator that does not move shows nothing",
            ));
        }
        if p.demonstrations_per_action == 0 {
            return Err(StageError::new(
                "param `demonstrations_per_action` is 0; demonstrate each action at least once",
            ));
        }
        let net = read_network(ctx, "network")?;
        let clusters = read_clusters(ctx, "clusters")?;
        let world = read_world(ctx, "world")?;
        let aff = Affordances::new(&net)?;
        let viewpoint = world
            .viewpoint
            .with_noise_scaled(p.noise_scale)
            .with_speed_scaled(p.speed_scale);
        let mut rng = ctx.rng();
        let condition = external_view(
            &aff,
            &clusters,
            &world,
            &viewpoint,
            p.demonstrations_per_action,
            &mut rng,
        )?;
        let actions: Vec<String> = aff.states(aff.action).to_vec();
        let by_evidence = condition
            .by_evidence
            .iter()
            .map(|(ev, conf)| {
                let shown: Vec<usize> = (0..actions.len()).filter(|&a| conf.n(a) > 0).collect();
                EvidenceErrors {
                    evidence: ev.name().to_string(),
                    actions: shown.iter().map(|&a| actions[a].clone()).collect(),
                    errors: shown.iter().map(|&a| conf.error(a)).collect(),
                    n: shown.iter().map(|&a| conf.n(a)).collect(),
                    confusion: shown.iter().map(|&a| conf.counts[a].clone()).collect(),
                }
            })
            .collect();
        let point = RecognitionPoint {
            noise_scale: p.noise_scale,
            speed_scale: p.speed_scale,
            demonstrations_per_action: p.demonstrations_per_action,
            by_evidence,
        };
        ctx.output_json("point", &point)
    }
}

/// Params of `recognition_sensitivity`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivityParams {
    /// The evidence drawn in the charts (default effects_and_object, the pipeline's
    /// primary recognition); the table shows both.
    #[serde(default = "default_primary")]
    pub primary: RecognitionEvidence,
    /// The paper's band, as fractions (default [0.10, 0.15]).
    #[serde(default = "default_band")]
    pub band: [f64; 2],
}

fn default_primary() -> RecognitionEvidence {
    RecognitionEvidence::EffectsAndObject
}
fn default_band() -> [f64; 2] {
    [0.10, 0.15]
}

/// One row of the sensitivity table: a point, one evidence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensitivityRow {
    /// `noise` or `speed`: which scale the row varies.
    pub axis: String,
    pub scale: f64,
    pub evidence: String,
    pub actions: Vec<String>,
    pub errors: Vec<f64>,
    /// Every action's error within the band.
    pub all_in_band: bool,
}

/// `recognition_sensitivity`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensitivitySummary {
    pub band: [f64; 2],
    pub primary: String,
    pub demonstrations_per_action: usize,
    pub rows: Vec<SensitivityRow>,
    /// For the primary evidence: the scales at which every action is in the band.
    pub noise_in_band: Vec<f64>,
    pub speed_in_band: Vec<f64>,
}

/// The aggregate stage kind.
pub struct RecognitionSensitivity;

const AXES: [(&str, &str); 2] = [
    (
        "noise",
        "viewpoint noise scale (× the calibrated random terms)",
    ),
    ("speed", "demonstrator speed scale (× the calibrated speed)"),
];

impl Stage for RecognitionSensitivity {
    type Params = SensitivityParams;
    const NAME: &'static str = "recognition_sensitivity";
    const VERSION: u32 = 1;
    const DOC: &'static str = "external-view recognition error against the viewpoint noise and the demonstrator speed: table and charts with the band and the calibrated default";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::many(
            "noise",
            "recognition_point results over noise_scale (speed_scale 1)",
        ),
        InputSpec::many(
            "speed",
            "recognition_point results over speed_scale (noise_scale 1)",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 7>(&[
        &table_outputs(
            (
                "sensitivity.md",
                "error per action at every scale, both evidences, the band check",
            ),
            (
                "sensitivity.csv",
                "axis,scale,evidence,action,error,in_band",
            ),
            (
                "sensitivity.json",
                "every row and the scales at which all actions are in the band",
            ),
        ),
        &figure_outputs(
            ["noise_svg", "noise_png"],
            ["noise.svg", "noise.png"],
            "error per action against the noise scale, band and default marked",
        ),
        &figure_outputs(
            ["speed_svg", "speed_png"],
            ["speed.svg", "speed.png"],
            "error per action against the speed scale, band and default marked",
        ),
    ]);

    fn run(&self, p: SensitivityParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        if !(0.0 <= p.band[0] && p.band[0] <= p.band[1] && p.band[1] <= 1.0) {
            return Err(StageError::new(format!(
                "param `band`: [{}, {}] is not a range of fractions [low, high] within [0, 1]",
                p.band[0], p.band[1]
            )));
        }
        let in_band = |e: f64| e >= p.band[0] - 1e-12 && e <= p.band[1] + 1e-12;
        let mut rows = Vec::new();
        let mut per_action = 0;
        for (axis, _) in AXES {
            let mut points: Vec<RecognitionPoint> = ctx.inputs_json(axis)?;
            if points.is_empty() {
                return Err(StageError::new(format!("input `{axis}` holds no points")));
            }
            let other = |q: &RecognitionPoint| {
                if axis == "noise" {
                    q.speed_scale
                } else {
                    q.noise_scale
                }
            };
            if let Some(q) = points.iter().find(|q| other(q) != 1.0) {
                return Err(StageError::new(format!(
                    "input `{axis}`: a point has noise_scale {} and speed_scale {}; the {axis} axis holds the other scale at 1",
                    q.noise_scale, q.speed_scale
                )));
            }
            points.sort_by(|a, b| scale_of(axis, a).total_cmp(&scale_of(axis, b)));
            per_action = per_action.max(
                points
                    .iter()
                    .map(|q| q.demonstrations_per_action)
                    .max()
                    .unwrap_or(0),
            );
            for q in &points {
                for e in &q.by_evidence {
                    rows.push(SensitivityRow {
                        axis: axis.to_string(),
                        scale: scale_of(axis, q),
                        evidence: e.evidence.clone(),
                        actions: e.actions.clone(),
                        errors: e.errors.clone(),
                        all_in_band: e.errors.iter().all(|&x| in_band(x)),
                    });
                }
            }
        }
        let in_band_scales = |axis: &str| -> Vec<f64> {
            rows.iter()
                .filter(|r| r.axis == axis && r.evidence == p.primary.name() && r.all_in_band)
                .map(|r| r.scale)
                .collect()
        };
        let summary = SensitivitySummary {
            band: p.band,
            primary: p.primary.name().to_string(),
            demonstrations_per_action: per_action,
            noise_in_band: in_band_scales("noise"),
            speed_in_band: in_band_scales("speed"),
            rows,
        };
        let md = markdown(&summary, &p);
        let csv = csv(&summary, &in_band).map_err(figure_error("the sensitivity table"))?;
        output_tables(ctx, md, csv, &summary)?;
        for (axis, x_label) in AXES {
            let chart = chart(&summary, &p, axis, x_label);
            let what = format!("the {axis} sensitivity chart");
            let (svg, png) = (format!("{axis}_svg"), format!("{axis}_png"));
            output_figure(ctx, &svg, &png, &chart, (1080, 720), figure_error(&what))?;
        }
        Ok(())
    }
}

fn scale_of(axis: &str, q: &RecognitionPoint) -> f64 {
    if axis == "noise" {
        q.noise_scale
    } else {
        q.speed_scale
    }
}

fn pct(v: f64) -> String {
    format!("{} %", format_fixed(100.0 * v, 1))
}

fn chart(s: &SensitivitySummary, p: &SensitivityParams, axis: &str, x_label: &str) -> LineChart {
    let rows: Vec<&SensitivityRow> = s
        .rows
        .iter()
        .filter(|r| r.axis == axis && r.evidence == s.primary)
        .collect();
    let (lo, hi) = rows.iter().fold((1.0f64, 1.0f64), |(lo, hi), r| {
        (lo.min(r.scale), hi.max(r.scale))
    });
    let top = rows
        .iter()
        .flat_map(|r| r.errors.iter().copied())
        .fold(p.band[1], f64::max);
    let mut c = LineChart::new(
        format!(
            "Recognition error vs. {} ({})",
            if axis == "noise" {
                "viewpoint noise"
            } else {
                "demonstrator speed"
            },
            p.primary.label()
        ),
        x_label,
        "recognition error (%)",
    )
    .x_range(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
    .y_range(0.0, (110.0 * top).ceil().max(20.0));
    // Errors grow with noise (the upper left is free) and fall with speed (the right is
    // free below the calibrated default's label, which sits at the top).
    c.legend = if axis == "noise" {
        LegendPosition::UpperLeft
    } else {
        LegendPosition::MiddleRight
    };
    let actions = rows.first().map(|r| r.actions.clone()).unwrap_or_default();
    let markers = [
        Marker::Circle,
        Marker::Square,
        Marker::Triangle,
        Marker::Diamond,
    ];
    for (k, action) in actions.iter().enumerate() {
        let points = rows
            .iter()
            .filter_map(|r| {
                let i = r.actions.iter().position(|a| a == action)?;
                Some(Point::new(r.scale, 100.0 * r.errors[i]))
            })
            .collect();
        c = c.with_series(
            Series::new(action.clone(), points)
                .spread(SpreadStyle::None)
                .marker(markers[k % markers.len()]),
        );
    }
    c.with_annotation(Annotation::Region {
        x: (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo)),
        y: (100.0 * p.band[0], 100.0 * p.band[1]),
        label: format!(
            "paper: {}–{} % for every action",
            format_fixed(100.0 * p.band[0], 0),
            format_fixed(100.0 * p.band[1], 0)
        ),
    })
    .with_annotation(Annotation::VerticalLine {
        x: 1.0,
        label: "calibrated default (datasets/world.yaml)".into(),
    })
}

fn csv(
    s: &SensitivitySummary,
    in_band: &dyn Fn(f64) -> bool,
) -> Result<String, figures::FigureError> {
    let mut t = Table::new(["axis", "scale", "evidence", "action", "error", "in_band"]);
    for r in &s.rows {
        for (a, e) in r.actions.iter().zip(&r.errors) {
            t.push_row([
                r.axis.clone(),
                r.scale.to_string(),
                r.evidence.clone(),
                a.clone(),
                e.to_string(),
                u8::from(in_band(*e)).to_string(),
            ])?;
        }
    }
    Ok(t.to_csv())
}

fn markdown(s: &SensitivitySummary, p: &SensitivityParams) -> String {
    let band = format!(
        "{}–{} %",
        format_fixed(100.0 * p.band[0], 0),
        format_fixed(100.0 * p.band[1], 0)
    );
    let mut out = format!(
        "# Recognition error against the viewpoint\n\n\
         The external-view error is **calibrated**: the viewpoint's noise terms and the \
         demonstrator's speed in `datasets/world.yaml` were set by a search aiming at 12.5 %, \
         the middle of the paper's {band} band. Here the calibrated viewpoint is changed one \
         knob at a time: the **noise scale** multiplies its random terms (velocity and \
         contact noise, spread of the view angle), the **speed scale** the demonstrator's \
         speed. {} demonstrations per action at every point (binomial sd of an error near \
         12.5 %: {} points). Scale 1 is the calibrated default (a different random draw from \
         the `recognition` stage's, so its numbers differ within that sd).\n\n",
        s.demonstrations_per_action,
        format_fixed(
            100.0 * (0.125 * 0.875 / s.demonstrations_per_action.max(1) as f64).sqrt(),
            2
        )
    );
    for (axis, title) in [("noise", "Noise scale"), ("speed", "Speed scale")] {
        let rows: Vec<&SensitivityRow> = s.rows.iter().filter(|r| r.axis == axis).collect();
        let Some(first) = rows.first() else { continue };
        let mut headers = vec![title.to_string(), "evidence".to_string()];
        headers.extend(first.actions.iter().cloned());
        headers.push(format!("all in {band}"));
        let mut align = vec![Align::Right; headers.len()];
        align[1] = Align::Left;
        let Ok(mut t) = Table::new(headers).with_align(&align) else {
            continue;
        };
        for r in &rows {
            let mut row = vec![
                if r.scale == 1.0 {
                    "**1 (default)**".to_string()
                } else {
                    format!("{}", r.scale)
                },
                RecognitionEvidence::ALL
                    .iter()
                    .find(|e| e.name() == r.evidence)
                    .map_or(r.evidence.clone(), |e| e.label().to_string()),
            ];
            row.extend(r.errors.iter().map(|&e| pct(e)));
            row.push(if r.all_in_band { "yes" } else { "no" }.to_string());
            if t.push_row(row).is_err() {
                continue;
            }
        }
        out.push_str(&format!("## {title}\n\n"));
        out.push_str(&t.to_markdown());
        out.push('\n');
    }
    let list = |v: &[f64]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.iter()
                .map(|x| format!("{x}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    out.push_str(&format!(
        "Scales at which every action is in the band ({}): noise {}; speed {}.\n",
        p.primary.label(),
        list(&s.noise_in_band),
        list(&s.speed_in_band)
    ));
    out
}

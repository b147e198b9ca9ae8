//! `report`: every result and figure of the pipeline in one Markdown and one self-contained
//! HTML report (`figures::markdown_to_html`): the affordance network, action recognition and
//! its sensitivity to the calibrated viewpoint, the extracted world model (outcome table and
//! Fig. 6), Table I (and, when connected, its sweep over η, refine_map and pipeline seed),
//! the undemonstrated states, Fig. 7, Fig. 9 under both error models, the end-to-end
//! experiment and experimentation, robustness over 20 simulated robots and the limits
//! (`report_limits`: a three-slot task, several states left out, the affordances ablated);
//! a headline table with the paper's numbers beside ours
//! (`datasets/paper/results.yaml`) and, per row, whether the result is *reproduced*
//! (computed, matches the paper), *calibrated* (a parameter was set to land on the paper's
//! figure) or *chosen* (a value the paper does not give, with its sensitivity); and the
//! BLAKE3 hash of every artifact it shows.
//!
//! Every input is optional, so the report also renders a partial pipeline: a section whose
//! inputs are not connected says so. The figures the report shows are also written as its
//! own outputs (a placeholder when unconnected), so that `results/report/report.md` finds
//! them beside it; the HTML embeds them.

use engine::{Digest, InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, AssetResolver, Table, format_fixed, markdown_to_html, parse_csv};
use serde::Deserialize;

use super::experimentation::{ExperimentationSummary, loss_verdict};
use super::fig7::Fig7Summary;
use super::fig9::{ErrorModelKind, Fig9Summary, RateSummary};
use super::fig9_models::Fig9ModelsSummary;
use super::imitate::ImitateSummary;
use super::paper::{PaperResults, paper_input};
use super::provenance::{Finding, status_of};
use super::report_experimentation::{
    COMPARE_FIGURES, COMPARE_INPUTS, experimentation_more_sections,
};
use super::table1::{ExperimentSummary, Table1Summary};
use super::undemonstrated::UndemonstratedSummary;
use crate::affordance::recognition_sweep::SensitivitySummary;
use crate::interval::{count_with_interval, t_interval, wilson};

pub struct Report;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportParams {
    /// Title of the report.
    #[serde(default = "default_title")]
    pub title: String,
}

fn default_title() -> String {
    "Affordance-based imitation learning in robots: reproduction report".into()
}

pub(super) const fn input(name: &'static str, doc: &'static str) -> InputSpec {
    InputSpec::optional(name, doc)
}

/// The figures the report shows, as (input, output file name) pairs; the report's output
/// of each figure is named like its input.
const FIGURES: [(&str, &str); 13] = [
    ("network_svg", "network.svg"),
    ("recognition_svg", "recognition.svg"),
    ("recognition_noise_svg", "recognition_noise.svg"),
    ("recognition_speed_svg", "recognition_speed.svg"),
    ("fig6_svg", "fig6.svg"),
    ("table1_sweep_svg", "table1_sweep.svg"),
    ("fig7_svg", "fig7.svg"),
    ("fig9_svg", "fig9.svg"),
    ("fig9_models_svg", "fig9_models.svg"),
    ("experimentation_correct_svg", "experimentation_correct.svg"),
    ("experimentation_loss_svg", "experimentation_loss.svg"),
    COMPARE_FIGURES[0],
    COMPARE_FIGURES[1],
];

const fn figure_output(name: &'static str, file: &'static str) -> OutputSpec {
    OutputSpec::published(
        name,
        file,
        "copy of a figure the report shows (a placeholder when its input is not connected)",
    )
}

impl Stage for Report {
    type Params = ReportParams;
    const NAME: &'static str = "report";
    const VERSION: u32 = 2;
    const DOC: &'static str = "every result and figure in one Markdown and one self-contained HTML report, the paper's numbers beside ours (reproduced / calibrated / chosen), BLAKE3 of every artifact shown";
    const INPUTS: &'static [InputSpec] = &[
        paper_input("the paper's reported figures (datasets/paper/results.yaml)"),
        input(
            "network_summary",
            "affordance network summary (learn_affordances.summary)",
        ),
        input(
            "network_edges",
            "edge posteriors of the structure search (learn_affordances.edges CSV)",
        ),
        input(
            "network_svg",
            "affordance network drawing, Fig. 4 (learn_affordances.svg)",
        ),
        input("recognition", "recognition results (recognition.markdown)"),
        input(
            "recognition_errors",
            "recognition errors per action (recognition.errors CSV)",
        ),
        input(
            "recognition_svg",
            "recognition error plot (recognition.error_svg)",
        ),
        input(
            "outcomes",
            "per-slot outcome table (extract_transitions.table_md)",
        ),
        input(
            "outcomes_csv",
            "per-slot outcome table CSV (extract_transitions.table_csv)",
        ),
        input(
            "projection",
            "projection report (extract_transitions.projection)",
        ),
        input(
            "fig6_svg",
            "Fig. 6 transition diagrams (extract_transitions.svg)",
        ),
        input("table1", "Table I (table1.markdown)"),
        input("table1_summary", "Table I summary (table1.summary)"),
        input("fig9", "Fig. 9 table (fig9.markdown)"),
        input("fig9_summary", "Fig. 9 summary (fig9.summary)"),
        input("fig9_svg", "Fig. 9 plot (fig9.svg)"),
        input(
            "demonstrations",
            "recorded demonstrations (record_demonstrations.summary)",
        ),
        input("imitate", "end-to-end result (imitate.markdown)"),
        input("imitate_summary", "end-to-end summary (imitate.summary)"),
        input(
            "recognition_sensitivity",
            "recognition error against the viewpoint (recognition_sensitivity.markdown)",
        ),
        input(
            "recognition_sensitivity_summary",
            "the same as JSON (recognition_sensitivity.summary)",
        ),
        input(
            "recognition_noise_svg",
            "error against the noise scale (recognition_sensitivity.noise_svg)",
        ),
        input(
            "recognition_speed_svg",
            "error against the speed scale (recognition_sensitivity.speed_svg)",
        ),
        input(
            "table1_sweep",
            "Table I over eta, refine_map and pipeline seed (the sweep's Markdown)",
        ),
        input("table1_sweep_svg", "the sweep's heat map (SVG)"),
        input(
            "mapping_table1",
            "Table I under other readings of the effect→outcome mapping (a sweep's Markdown)",
        ),
        input(
            "mapping_fig7",
            "Fig. 7 under other readings of the effect→outcome mapping (a sweep's Markdown)",
        ),
        input(
            "birl_table1",
            "Table I against the discount, the reward grid step and the chain length (a sweep's Markdown)",
        ),
        input(
            "birl_fig7",
            "Fig. 7 against the discount, the reward grid step and the chain length (a sweep's Markdown)",
        ),
        input(
            "mapping_fig9",
            "Fig. 9 under other readings of the effect→outcome mapping (a sweep's Markdown)",
        ),
        input(
            "birl_fig9",
            "Fig. 9 against the discount, the reward grid step and the chain length (a sweep's Markdown)",
        ),
        input(
            "robots",
            "recognition and Fig. 9 over pipeline seeds (robustness.markdown)",
        ),
        input("robots_summary", "the same as JSON (robustness.summary)"),
        input(
            "held_out",
            "several states left out, with and without the affordances (held_out.markdown)",
        ),
        input(
            "three_slots_table1",
            "Table I on the three-slot task (table1.markdown)",
        ),
        input(
            "three_slots_table1_summary",
            "the same as JSON (table1.summary)",
        ),
        input(
            "three_slots_fig9",
            "Fig. 9 on the three-slot task (fig9.markdown)",
        ),
        input(
            "three_slots_fig9_summary",
            "the same as JSON (fig9.summary)",
        ),
        input(
            "undemonstrated",
            "states left out of the demonstration (undemonstrated.markdown)",
        ),
        input(
            "undemonstrated_summary",
            "the same as JSON (undemonstrated.summary)",
        ),
        input(
            "fig7",
            "Fig. 7: the learned policy executed (fig7.markdown)",
        ),
        input("fig7_summary", "Fig. 7 statistics (fig7.summary)"),
        input("fig7_svg", "Fig. 7 strip (fig7.svg)"),
        input(
            "fig9_models",
            "Fig. 9 under both error models (fig9_models.markdown)",
        ),
        input(
            "fig9_models_summary",
            "the same as JSON (fig9_models.summary)",
        ),
        input("fig9_models_svg", "both curves (fig9_models.svg)"),
        input(
            "experimentation",
            "experimentation on an inaccurate model (experimentation.markdown)",
        ),
        input(
            "experimentation_summary",
            "the same as JSON (experimentation.summary)",
        ),
        input(
            "experimentation_correct_svg",
            "states correct against episodes (experimentation.correct_svg)",
        ),
        input(
            "experimentation_loss_svg",
            "value loss against episodes (experimentation.loss_svg)",
        ),
        COMPARE_INPUTS[0],
        COMPARE_INPUTS[1],
        COMPARE_INPUTS[2],
        COMPARE_INPUTS[3],
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::published(
            "markdown",
            "report.md",
            "the report as Markdown (figures beside it in results/report/)",
        ),
        OutputSpec::published(
            "html",
            "report.html",
            "the report as one self-contained HTML file (figures embedded)",
        ),
        figure_output("network_svg", "network.svg"),
        figure_output("recognition_svg", "recognition.svg"),
        figure_output("recognition_noise_svg", "recognition_noise.svg"),
        figure_output("recognition_speed_svg", "recognition_speed.svg"),
        figure_output("fig6_svg", "fig6.svg"),
        figure_output("table1_sweep_svg", "table1_sweep.svg"),
        figure_output("fig7_svg", "fig7.svg"),
        figure_output("fig9_svg", "fig9.svg"),
        figure_output("fig9_models_svg", "fig9_models.svg"),
        figure_output("experimentation_correct_svg", "experimentation_correct.svg"),
        figure_output("experimentation_loss_svg", "experimentation_loss.svg"),
        figure_output(COMPARE_FIGURES[0].0, COMPARE_FIGURES[0].1),
        figure_output(COMPARE_FIGURES[1].0, COMPARE_FIGURES[1].1),
    ];

    fn run(&self, p: ReportParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let report = build(ctx, &p.title)?;
        let mut assets = AssetResolver::new();
        for (name, file) in FIGURES {
            let bytes = match ctx.inputs(name)?.first() {
                Some(b) => b.to_vec(),
                None => placeholder_svg(name).into_bytes(),
            };
            assets.insert(file, "image/svg+xml", bytes.clone());
            ctx.output(name, bytes)?;
        }
        let html = markdown_to_html(&report, &p.title, &assets);
        ctx.output("markdown", report.into_bytes())?;
        ctx.output("html", html.into_bytes())
    }
}

fn placeholder_svg(input: &str) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"480\" height=\"60\" viewBox=\"0 0 480 60\">\
         <rect width=\"480\" height=\"60\" fill=\"#f6f6f6\" stroke=\"#cccccc\"/>\
         <text x=\"240\" y=\"35\" text-anchor=\"middle\" font-family=\"{}\" font-size=\"14\">input `{input}` is not connected</text></svg>\n",
        figures::FONT_FAMILY
    )
}

/// A connected input's text, or `None` when unconnected.
fn text<'a>(ctx: &'a StageContext<'_>, name: &str) -> Result<Option<&'a str>, StageError> {
    match ctx.inputs(name)?.first() {
        None => Ok(None),
        Some(b) => std::str::from_utf8(b)
            .map(Some)
            .map_err(|e| StageError::new(format!("input `{name}`: not UTF-8 text: {e}"))),
    }
}

pub(super) fn json<T: serde::de::DeserializeOwned>(
    ctx: &StageContext<'_>,
    name: &str,
) -> Result<Option<T>, StageError> {
    match text(ctx, name)? {
        None => Ok(None),
        Some(t) => serde_json::from_str(t)
            .map(Some)
            .map_err(|e| StageError::new(format!("input `{name}`: {e}"))),
    }
}

/// Shifts every ATX heading outside fenced code down by `levels` (so an upstream `# Title`
/// becomes a subsection), capped at level 6.
pub fn demote_headings(md: &str, levels: usize) -> String {
    shift_headings(md, levels as isize)
}

/// The ATX heading level of `line` (`## x`: 2), `None` for any other line and for every
/// line inside fenced code; `fenced` carries whether a fence is open from line to line.
fn heading_level(line: &str, fenced: &mut bool) -> Option<usize> {
    let trimmed = line.trim_start();
    if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
        *fenced = !*fenced;
    }
    let hashes = line.chars().take_while(|&c| c == '#').count();
    (!*fenced && (1..=6).contains(&hashes) && line[hashes..].starts_with(' ')).then_some(hashes)
}

fn not_connected(names: &[&str]) -> String {
    format!(
        "_Not in this run: input{} {} not connected._\n\n",
        if names.len() > 1 { "s" } else { "" },
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// Moves every ATX heading outside fenced code by `shift` levels (negative: up), kept
/// within 1..=6.
fn shift_headings(md: &str, shift: isize) -> String {
    let mut out = String::with_capacity(md.len() + 64);
    let mut fenced = false;
    for line in md.lines() {
        match heading_level(line, &mut fenced) {
            Some(hashes) => {
                let level = (hashes as isize + shift).clamp(1, 6) as usize;
                out.push_str(&"#".repeat(level));
                out.push_str(&line[hashes..]);
            }
            None => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// An upstream Markdown document as the body of a report section at heading `level`: its
/// own title (a leading heading) is dropped, because the report's section heading names it,
/// and its other headings are moved so that the shallowest becomes level `level + 1`.
pub fn section_body(md: &str, level: usize) -> String {
    let mut lines = md.lines().skip_while(|l| l.trim().is_empty()).peekable();
    let body: Vec<&str> = match lines.peek() {
        Some(first) if first.starts_with('#') && first.trim_start_matches('#').starts_with(' ') => {
            lines.skip(1).skip_while(|l| l.trim().is_empty()).collect()
        }
        _ => lines.collect(),
    };
    let body = body.join("\n");
    let mut fenced = false;
    let shallowest = body
        .lines()
        .filter_map(|line| heading_level(line, &mut fenced))
        .min();
    match shallowest {
        Some(s) => shift_headings(&body, (level + 1) as isize - s as isize),
        None => format!("{body}\n"),
    }
}

/// A connected input's Markdown as the body of the section at heading `level` (its title
/// dropped, see [`section_body`]).
pub(super) fn section(
    out: &mut String,
    ctx: &StageContext<'_>,
    name: &str,
    level: usize,
) -> Result<(), StageError> {
    place(out, ctx, name, |t| section_body(t, level))
}

/// A connected input's Markdown kept whole, its headings moved down by `levels` (a second
/// document in one section, whose title is not the section's).
fn section_at(
    out: &mut String,
    ctx: &StageContext<'_>,
    name: &str,
    levels: usize,
) -> Result<(), StageError> {
    place(out, ctx, name, |t| demote_headings(t, levels))
}

/// A connected input's Markdown as `shape` makes it, or a note that it is not connected.
fn place(
    out: &mut String,
    ctx: &StageContext<'_>,
    name: &str,
    shape: impl Fn(&str) -> String,
) -> Result<(), StageError> {
    match text(ctx, name)? {
        Some(t) => {
            out.push_str(&shape(t));
            out.push('\n');
        }
        None => out.push_str(&not_connected(&[name])),
    }
    Ok(())
}

/// The projection report (JSON) as a two-column table, nested fields flattened to dotted
/// names in the JSON's own (sorted) key order.
fn projection_table(json: &str) -> Result<String, StageError> {
    let v: serde_json::Value = serde_json::from_str(json)
        .map_err(|e| StageError::new(format!("input `projection`: {e}")))?;
    fn flatten(prefix: &str, v: &serde_json::Value, rows: &mut Vec<(String, String)>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    flatten(&name, x, rows);
                }
            }
            serde_json::Value::Array(a) => rows.push((
                prefix.to_string(),
                a.iter()
                    .map(|x| match x {
                        serde_json::Value::String(s) => s.clone(),
                        other => other.to_string(),
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
            )),
            serde_json::Value::String(s) => rows.push((prefix.to_string(), s.clone())),
            serde_json::Value::Number(n) => rows.push((
                prefix.to_string(),
                match n.as_f64() {
                    Some(f) if n.is_f64() => format!("{f:.3e}"),
                    _ => n.to_string(),
                },
            )),
            other => rows.push((prefix.to_string(), other.to_string())),
        }
    }
    let mut rows = Vec::new();
    flatten("", &v, &mut rows);
    let fig = |e: figures::FigureError| StageError::new(format!("projection table: {e}"));
    let mut t = Table::new(["field", "value"])
        .with_align(&[Align::Left, Align::Left])
        .map_err(fig)?;
    for (k, x) in rows {
        t.push_row([format!("`{k}`"), x]).map_err(fig)?;
    }
    Ok(t.to_markdown())
}

pub(super) fn figure(out: &mut String, ctx: &StageContext<'_>, input: &str, alt: &str) {
    let file = FIGURES
        .iter()
        .find(|(i, _)| *i == input)
        .map(|(_, f)| *f)
        .expect("a declared figure");
    if ctx.has_input(input) {
        out.push_str(&format!("![{alt}]({file})\n\n"));
    } else {
        out.push_str(&not_connected(&[input]));
    }
}

/// One action's external-view recognition error: the rate, and the counts it comes from.
struct ActionError {
    action: String,
    error: f64,
    errors: usize,
    n: usize,
}

impl ActionError {
    /// "grasp 13.7 % [12.5, 15.0]": the rate with its Wilson 95 % interval.
    fn cell(&self) -> String {
        match wilson(self.errors, self.n) {
            Some(i) => format!(
                "{} {} {}",
                self.action,
                pct(self.error),
                i.brackets(100.0, 1)
            ),
            None => format!("{} {}", self.action, pct(self.error)),
        }
    }
}

/// External-view error per action from the recognition errors CSV, for one evidence kind.
fn external_errors(csv: &str, evidence: &str) -> Result<Vec<ActionError>, StageError> {
    let rows =
        parse_csv(csv).map_err(|e| StageError::new(format!("input `recognition_errors`: {e}")))?;
    let Some(header) = rows.first() else {
        return Ok(Vec::new());
    };
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            StageError::new(format!("input `recognition_errors`: no column `{name}`"))
        })
    };
    let (c, e, a, err) = (
        col("condition")?,
        col("evidence")?,
        col("action")?,
        col("error")?,
    );
    let (n, count) = (col("n")?, col("errors")?);
    let number = |r: &[String], k: usize| -> Result<f64, StageError> {
        r.get(k)
            .map(String::as_str)
            .unwrap_or("")
            .parse::<f64>()
            .map_err(|x| {
                StageError::new(format!(
                    "input `recognition_errors`: {} `{}`: {x}",
                    header[k],
                    r.get(k).map(String::as_str).unwrap_or("")
                ))
            })
    };
    rows[1..]
        .iter()
        .filter(|r| {
            r.get(c).map(String::as_str) == Some("external_view")
                && r.get(e).map(String::as_str) == Some(evidence)
        })
        .map(|r| {
            Ok(ActionError {
                action: r[a].clone(),
                error: number(r, err)?,
                errors: number(r, count)? as usize,
                n: number(r, n)? as usize,
            })
        })
        .collect()
}

/// Largest |ours - reference| over the outcome table CSV's reference columns.
fn outcome_difference(csv: &str) -> Result<Option<f64>, StageError> {
    let rows = parse_csv(csv).map_err(|e| StageError::new(format!("input `outcomes_csv`: {e}")))?;
    let Some(header) = rows.first() else {
        return Ok(None);
    };
    let mut worst: Option<f64> = None;
    for o in ["removed", "same", "invalid"] {
        let (Some(ours), Some(reference)) = (
            header.iter().position(|h| h == o),
            header.iter().position(|h| *h == format!("ref_{o}")),
        ) else {
            continue;
        };
        for r in &rows[1..] {
            if let (Ok(a), Ok(b)) = (r[ours].parse::<f64>(), r[reference].parse::<f64>()) {
                worst = Some(worst.unwrap_or(0.0).max((a - b).abs()));
            }
        }
    }
    Ok(worst)
}

fn pct(v: f64) -> String {
    format!("{} %", format_fixed(100.0 * v, 1))
}

/// Per-action errors of the primary evidence at `scale` on `axis`, as "a–b %".
fn error_span(s: &SensitivitySummary, axis: &str, scale: f64) -> Option<String> {
    let r = s
        .rows
        .iter()
        .find(|r| r.axis == axis && r.evidence == s.primary && r.scale == scale)?;
    let lo = r.errors.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = r.errors.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Some(format!(
        "{}–{} %",
        format_fixed(100.0 * lo, 1),
        format_fixed(100.0 * hi, 1)
    ))
}

/// The error of one action at `scale` on `axis` (primary evidence).
fn action_error(s: &SensitivitySummary, axis: &str, scale: f64, action: &str) -> Option<f64> {
    let r = s
        .rows
        .iter()
        .find(|r| r.axis == axis && r.evidence == s.primary && r.scale == scale)?;
    let i = r.actions.iter().position(|a| a == action)?;
    Some(r.errors[i])
}

/// The headline table: one row per result, the paper's figure, ours, and what kind of
/// agreement it is.
pub(super) struct Headline<'a> {
    pub(super) ctx: &'a StageContext<'a>,
    paper: Option<&'a PaperResults>,
    table: Table,
}

impl Headline<'_> {
    /// One row: result, the paper's figure, ours, the row's target with whether this run
    /// meets it, and the status. A missed target overrides the status: the row then says
    /// **not reproduced** before what the status would otherwise be.
    pub(super) fn row(
        &mut self,
        result: String,
        paper: String,
        ours: String,
        target: Target,
        status: String,
    ) -> Result<(), StageError> {
        let status = if target.met == Some(false) {
            format!("**not reproduced**: the target is missed in this run; otherwise {status}")
        } else {
            status
        };
        self.table
            .push_row([result, paper, ours, target.cell(), status])
            .map_err(summary_table_error)
    }
}

/// A summary row's target and whether this run meets it (`None`: no target, or nothing to
/// judge it by in this run).
pub struct Target {
    pub what: String,
    pub met: Option<bool>,
}

impl Target {
    pub(super) fn none() -> Self {
        Target {
            what: String::new(),
            met: None,
        }
    }

    fn new(what: impl Into<String>, met: bool) -> Self {
        Target {
            what: what.into(),
            met: Some(met),
        }
    }

    /// "what: ✓ met" / "what: ✗ **missed**" / "–".
    pub fn cell(&self) -> String {
        match self.met {
            None if self.what.is_empty() => dash(),
            None => format!("{}: not judged in this run", self.what),
            Some(true) => format!("{}: ✓ met", self.what),
            Some(false) => format!("{}: ✗ **missed**", self.what),
        }
    }
}

/// Derived seeds at which a criterion must hold: 95 % of them, rounded up (19 of 20).
fn seeds_needed(seeds: usize) -> usize {
    (seeds * 19).div_ceil(20)
}

/// Arcs at Color in the edge-posterior CSV (`from,to,posterior,in_network`).
struct ColorArcs {
    arcs: usize,
    in_network: usize,
    max_posterior: f64,
}

fn color_arcs(csv: &str) -> Result<ColorArcs, StageError> {
    let bad = |m: String| StageError::new(format!("input `network_edges`: {m}"));
    let rows = parse_csv(csv).map_err(|e| bad(e.to_string()))?;
    let Some(header) = rows.first() else {
        return Err(bad(
            "empty CSV; expected the header from,to,posterior,in_network".into(),
        ));
    };
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(format!("no column `{name}` (header: {})", header.join(","))))
    };
    let (f, t, p, n) = (
        col("from")?,
        col("to")?,
        col("posterior")?,
        col("in_network")?,
    );
    let mut c = ColorArcs {
        arcs: 0,
        in_network: 0,
        max_posterior: 0.0,
    };
    for (i, r) in rows[1..].iter().enumerate() {
        let num = |k: usize| -> Result<f64, StageError> {
            let v = r.get(k).map(String::as_str).unwrap_or("");
            v.parse::<f64>().map_err(|e| {
                bad(format!(
                    "line {}: `{v}` in column `{}` is not a number: {e}",
                    i + 2,
                    header[k]
                ))
            })
        };
        let inside = num(n)? > 0.5;
        let at_color =
            r.get(f).is_some_and(|x| x == "Color") || r.get(t).is_some_and(|x| x == "Color");
        if inside {
            c.arcs += 1;
        }
        if at_color {
            c.max_posterior = c.max_posterior.max(num(p)?);
            if inside {
                c.in_network += 1;
            }
        }
    }
    Ok(c)
}

fn dash() -> String {
    "–".to_string()
}

/// The upstream summaries the headline rows are computed from, each `None` when its input
/// is not connected; read before any row, in this order (a malformed one is named first).
struct Summaries {
    table1: Option<Table1Summary>,
    fig9: Option<Fig9Summary>,
    fig9_models: Option<Fig9ModelsSummary>,
    imitate: Option<ImitateSummary>,
    sensitivity: Option<SensitivitySummary>,
    fig7: Option<Fig7Summary>,
    undemonstrated: Option<UndemonstratedSummary>,
    experimentation: Option<ExperimentationSummary>,
}

impl Summaries {
    fn read(ctx: &StageContext<'_>) -> Result<Self, StageError> {
        Ok(Summaries {
            table1: json(ctx, "table1_summary")?,
            fig9: json(ctx, "fig9_summary")?,
            fig9_models: json(ctx, "fig9_models_summary")?,
            imitate: json(ctx, "imitate_summary")?,
            sensitivity: json(ctx, "recognition_sensitivity_summary")?,
            fig7: json(ctx, "fig7_summary")?,
            undemonstrated: json(ctx, "undemonstrated_summary")?,
            experimentation: json(ctx, "experimentation_summary")?,
        })
    }
}

/// The headline rows, in the report's order: each computed by its own function from the
/// inputs it needs, a row whose inputs are not connected left out (Table I says so).
fn headline(h: &mut Headline<'_>) -> Result<(), StageError> {
    let s = Summaries::read(h.ctx)?;
    network_row(h)?;
    recognition_row(h, s.sensitivity.as_ref())?;
    world_model_row(h)?;
    table1_rows(h, s.table1.as_ref())?;
    if let Some(u) = &s.undemonstrated {
        undemonstrated_row(h, u)?;
    }
    if let Some(f) = &s.fig7 {
        fig7_row(h, f)?;
    }
    if let Some(f) = &s.fig9 {
        fig9_row(h, f, s.fig9_models.as_ref())?;
    }
    super::report_limits::robots_row(h)?;
    if let Some(m) = &s.imitate {
        imitate_row(h, m)?;
    }
    if let Some(e) = &s.experimentation {
        experimentation_row(h, e)?;
    }
    Ok(())
}

/// Fig. 4: the affordance network's structure, from the edge posteriors.
fn network_row(h: &mut Headline<'_>) -> Result<(), StageError> {
    let Some(csv) = text(h.ctx, "network_edges")? else {
        return Ok(());
    };
    let c = color_arcs(csv)?;
    h.row(
        "Fig. 4: affordance network, the irrelevant feature separated (\"feature \
         selecting\")"
            .to_string(),
        "Color not linked to the effects (Fig. 4)".to_string(),
        format!(
            "{} arcs in the network, {} of them at Color; largest posterior of an arc at \
             Color {}",
            c.arcs,
            c.in_network,
            format_fixed(c.max_posterior, 3)
        ),
        Target::new(
            "no arc at Color, every arc at Color with posterior < 0.5",
            c.in_network == 0 && c.max_posterior < 0.5,
        ),
        "**reproduced**; in the simulated world colour has no effect by construction, so \
         this tests the structure learner (section 1)"
            .to_string(),
    )
}

/// Recognition from an external view: calibrated.
fn recognition_row(
    h: &mut Headline<'_>,
    sensitivity: Option<&SensitivitySummary>,
) -> Result<(), StageError> {
    let ctx = h.ctx;
    let primary = sensitivity.map_or("effects_and_object".to_string(), |s| s.primary.clone());
    let errors = text(ctx, "recognition_errors")?;
    let target = recognition_target(h.paper, errors, &primary)?;
    let ours = match errors {
        Some(csv) => {
            let per = |ev: &str| -> Result<String, StageError> {
                Ok(external_errors(csv, ev)?
                    .iter()
                    .map(ActionError::cell)
                    .collect::<Vec<_>>()
                    .join(", "))
            };
            format!(
                "effects: {}; effects + object: {}",
                per("effects")?,
                per("effects_and_object")?
            )
        }
        None => dash(),
    };
    h.row(
        "Action recognition from an external view, error per action".to_string(),
        h.paper
            .map(|p| {
                format!(
                    "{}–{} % for every action",
                    format_fixed(100.0 * p.recognition.error_rate_min, 0),
                    format_fixed(100.0 * p.recognition.error_rate_max, 0)
                )
            })
            .unwrap_or_else(dash),
        ours,
        target,
        calibrated_status(sensitivity),
    )
}

/// Every action's external-view error (`errors` CSV, `primary` evidence) in the paper's band.
fn recognition_target(
    paper: Option<&PaperResults>,
    errors: Option<&str>,
    primary: &str,
) -> Result<Target, StageError> {
    let band = paper.map(|p| (p.recognition.error_rate_min, p.recognition.error_rate_max));
    let (Some(csv), Some((lo, hi))) = (errors, band) else {
        return Ok(Target::none());
    };
    let errors = external_errors(csv, primary)?;
    Ok(Target::new(
        format!(
            "every action in {}–{} % ({})",
            format_fixed(100.0 * lo, 0),
            format_fixed(100.0 * hi, 0),
            primary.replace('_', " ")
        ),
        !errors.is_empty()
            && errors
                .iter()
                .all(|e| e.error >= lo - 1e-12 && e.error <= hi + 1e-12),
    ))
}

/// The recognition row's status: what was calibrated (by [`status_of`]), and how the errors
/// move around it.
fn calibrated_status(sensitivity: Option<&SensitivitySummary>) -> String {
    let mut note = String::new();
    if let Some(s) = sensitivity {
        if let (Some(lo), Some(hi)) = (error_span(s, "noise", 0.75), error_span(s, "noise", 1.25)) {
            note.push_str(&format!(
                "with the noise ×0.75 the errors are {lo}, ×1.25 {hi}"
            ));
        }
        if let (Some(slow), Some(fast)) = (
            action_error(s, "speed", 0.75, "grasp"),
            action_error(s, "speed", 1.25, "grasp"),
        ) {
            note.push_str(&format!(
                "; a demonstrator 25 % slower / faster makes grasps err {} / {}",
                pct(slow),
                pct(fast)
            ));
        }
        note.push_str(" (section 2.1)");
    }
    status_of(Finding::Recognition, &[]).cell(note.trim_start_matches("; "))
}

/// World model: the operator mapping is chosen.
fn world_model_row(h: &mut Headline<'_>) -> Result<(), StageError> {
    let ours = match text(h.ctx, "outcomes_csv")? {
        Some(csv) => match outcome_difference(csv)? {
            Some(d) => format!(
                "largest difference from the reference: {}",
                format_fixed(d, 2)
            ),
            None => "no reference columns (not the paper's task)".to_string(),
        },
        None => dash(),
    };
    h.row(
        "World model: per-slot outcome probabilities (Fig. 6)".to_string(),
        "Fig. 6's numbers are not available; reference: the same extraction from structure \
         S1 fitted to the real Baltazar trials (docs/modelling.md)"
            .to_string(),
        ours,
        Target::none(),
        status_of(Finding::WorldModel, &[]).cell(
            "the simulated trials were calibrated to the real trials' statistics; Table I \
             and Fig. 7 under two other readings: section 4.4",
        ),
    )
}

/// Table I: one row per experiment, or one saying it is not in this run.
fn table1_rows(h: &mut Headline<'_>, table1: Option<&Table1Summary>) -> Result<(), StageError> {
    let Some(t) = table1 else {
        return h.row(
            "Table I".to_string(),
            dash(),
            "not in this run".to_string(),
            Target::none(),
            dash(),
        );
    };
    let sweep = "section 4.2";
    let exp1_status = status_of(Finding::Exp1, &[]).cell(&format!(
        "at η = {} (its dependence on η and refine_map: {sweep})",
        t.settings.eta
    ));
    let exp2_status = status_of(Finding::Exp2, &[]).cell(&format!(
        "this run uses η = {}{}; how Exp. 2 depends on them is in {sweep}",
        t.settings.eta,
        if t.settings.refine_map {
            " with refine_map"
        } else {
            " without refine_map"
        }
    ));
    let paper = h.paper;
    table1_row(
        h,
        "Table I, Exp. 1 (error-free demonstration)",
        &t.exp1,
        paper.map(|p| p.table1.exp1_states_optimal),
        exp1_status,
    )?;
    table1_row(
        h,
        "Table I, Exp. 2 (incomplete and inaccurate demonstration)",
        &t.exp2,
        paper.map(|p| p.table1.exp2_states_matching),
        exp2_status,
    )
}

/// One Table I experiment `e`: the states matching at the stage seed and the seeds passing,
/// against the paper's `paper_states`.
fn table1_row(
    h: &mut Headline<'_>,
    name: &str,
    e: &ExperimentSummary,
    paper_states: Option<usize>,
    status: String,
) -> Result<(), StageError> {
    let need = seeds_needed(e.seeds);
    let states = paper_states.unwrap_or(e.own.scored);
    let target = Target::new(
        format!(
            "{states}/{} states at the stage seed and all states at ≥ {need}/{} seeds",
            e.own.scored, e.seeds
        ),
        e.own.matching >= states && e.seeds_passing >= need,
    );
    h.row(
        format!("{name}: {}", e.criterion),
        paper_states
            .map(|s| format!("{s}/{} states", e.own.scored))
            .unwrap_or_else(dash),
        format!(
            "{}/{} states at the stage seed; all states at {} derived seeds",
            e.own.matching,
            e.own.scored,
            count_with_interval(e.seeds_passing, e.seeds)
        ),
        target,
        status,
    )
}

/// Undemonstrated states: (E, Ball), the paper's, and the two-object states beyond it.
fn undemonstrated_row(h: &mut Headline<'_>, u: &UndemonstratedSummary) -> Result<(), StageError> {
    let paper_state = u.rows.iter().find(|r| r.state == "(E, Ball)");
    let two: Vec<_> = u.rows.iter().filter(|r| r.objects >= 2).collect();
    let (ok2, n2) = two
        .iter()
        .fold((0, 0), |(a, b), r| (a + r.seeds_optimal, b + r.seeds));
    let worst = u
        .rows
        .iter()
        .min_by_key(|r| (r.seeds_optimal, std::cmp::Reverse(r.objects)));
    let mut ours = String::new();
    if let Some(r) = paper_state {
        ours.push_str(&format!(
            "(E, Ball) left out: optimal at {} seeds; ",
            count_with_interval(r.seeds_optimal, r.seeds)
        ));
    }
    ours.push_str(&format!(
        "two-object states left out one at a time: optimal at {} seed runs",
        count_with_interval(ok2, n2)
    ));
    if let Some(w) = worst {
        ours.push_str(&format!(
            "; hardest: {} ({}/{}, learned {})",
            w.state, w.seeds_optimal, w.seeds, w.learned
        ));
    }
    let easy = paper_state.is_some_and(|r| {
        let rate = r.seeds_optimal as f64 / r.seeds.max(1) as f64;
        rate >= ok2 as f64 / n2.max(1) as f64
    });
    let target = match paper_state {
        Some(r) => Target::new(
            format!(
                "optimal at (E, Ball) at ≥ {}/{} seeds",
                seeds_needed(r.seeds),
                r.seeds
            ),
            r.seeds_optimal >= seeds_needed(r.seeds),
        ),
        None => Target::new("(E, Ball) left out", false),
    };
    h.row(
        "Undemonstrated states: what is learned where nobody demonstrated".to_string(),
        "Exp. 2 leaves out (E, Ball); TcR is learned there".to_string(),
        ours,
        target,
        if easy {
            "**reproduced** for (E, Ball), which is an easy case: a single Large Ball, \
             removed with certainty by one touch; the other states are beyond the paper \
             (section 4.3)"
                .to_string()
        } else {
            "**reproduced** for (E, Ball); the other states are beyond the paper \
             (section 4.3)"
                .to_string()
        },
    )
}

/// Fig. 7: the learned policy executed; judged against the best any policy reaches in the
/// same world (the rate's ceiling), so that the target can fail.
fn fig7_row(h: &mut Headline<'_>, f: &Fig7Summary) -> Result<(), StageError> {
    let s = &f.from_start;
    let ci = wilson(s.successes, s.rollouts);
    let optimal = (s.exact_success - s.best_success).abs() < 1e-9;
    h.row(
        format!("Fig. 7: the learned policy executed from {}", f.start),
        "one successful execution on the robot (photographs); no rate".to_string(),
        format!(
            "goal in {} rollouts in the simulated world (exact {}); the best any policy \
             reaches there: {}; the other {} end in INV ({}) or out of steps ({}); {} \
             actions on average when it succeeds",
            count_with_interval(s.successes, s.rollouts),
            pct(s.exact_success),
            pct(s.best_success),
            s.rollouts - s.successes,
            s.invalid,
            s.out_of_steps,
            s.mean_steps.map_or(dash(), |m| format_fixed(m, 2))
        ),
        Target::new(
            "the best achievable rate in this world within the 95 % CI of the rollouts' rate",
            ci.is_some_and(|i| i.contains(s.best_success)),
        ),
        format!(
            "**reproduced** (the execution, section 5); the rate is bounded by the simulated \
             world, not the learner: {}",
            if optimal {
                "the learned policy reaches the best rate any policy can"
            } else {
                "the learned policy falls short of the best rate"
            }
        ),
    )
}

/// "1.13 % [0.75, 1.51] at 15 %" for every rate up to `max_rate`: the mean with its t
/// interval over the trials.
fn fig9_means(rates: &[RateSummary], max_rate: f64) -> String {
    rates
        .iter()
        .filter(|r| r.error_rate <= max_rate + 1e-12)
        .map(|r| {
            let ci = t_interval(r.mean, r.sd, r.trials)
                .map_or_else(String::new, |i| format!(" {}", i.brackets(1.0, 2)));
            format!(
                "{} %{ci} at {} %",
                format_fixed(r.mean, 2),
                format_fixed(100.0 * r.error_rate, 0)
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Fig. 9: wrong actions at low error rates, judged under both error models: *reproduced*
/// only when both meet the target, else the error model is a chosen value.
fn fig9_row(
    h: &mut Headline<'_>,
    f: &Fig9Summary,
    models: Option<&Fig9ModelsSummary>,
) -> Result<(), StageError> {
    let target_pct = f.target_percent;
    let within = |worst: f64| worst <= target_pct + 1e-12;
    let uniform_met = f.target_met && within(f.worst_mean_within);
    let confusion = models.and_then(|m| m.model(ErrorModelKind::Confusion));
    let mut ours = format!(
        "uniform errors: mean {} ({} trials)",
        fig9_means(&f.rates, f.target_max_rate),
        f.trials
    );
    let mut also_chosen = Vec::new();
    let mut judged = format!(
        "uniform errors: {}",
        if uniform_met { "met" } else { "missed" }
    );
    if let Some(m) = confusion {
        ours.push_str(&format!(
            "; the recogniser's own confusions: mean {} ({} trials)",
            fig9_means(&m.rates, f.target_max_rate),
            m.trials
        ));
        let met = within(m.worst_mean_within);
        judged.push_str(&format!(
            "; confusion errors: {}, worst mean {} %",
            if met { "met" } else { "missed" },
            format_fixed(m.worst_mean_within, 2)
        ));
        if !met {
            also_chosen.push(format!(
                "the error model (the paper gives none): uniform errors meet the target, \
                 errors drawn from the recogniser's own confusions reach {} % at ≤ {} %",
                format_fixed(m.worst_mean_within, 2),
                format_fixed(100.0 * f.target_max_rate, 0)
            ));
        }
    }
    h.row(
        format!(
            "Fig. 9: wrong actions in the learned policy at recognition error rates ≤ {} %",
            format_fixed(100.0 * f.target_max_rate, 0)
        ),
        h.paper
            .map(|p| {
                format!(
                    "≈ {} % (\"{}\")",
                    p.fig9.wrong_actions_percent, p.fig9.statement
                )
            })
            .unwrap_or_else(dash),
        ours,
        Target::new(
            format!(
                "mean ≤ {} % at every rate ≤ {} % ({judged})",
                f.target_percent,
                format_fixed(100.0 * f.target_max_rate, 0)
            ),
            uniform_met,
        ),
        status_of(Finding::Fig9, &also_chosen).cell("section 6.1; means with 95 % t intervals"),
    )
}

/// End to end: imitation from recognised demonstrations.
fn imitate_row(h: &mut Headline<'_>, m: &ImitateSummary) -> Result<(), StageError> {
    h.row(
        "End to end: policy learned from demonstrations recognised by the network".to_string(),
        "not reported (the paper's demonstrations were given as pairs)".to_string(),
        format!(
            "optimal in {}/{} states from {} pairs with {} recognition errors; all states at {} derived seeds",
            m.correct,
            m.scored,
            m.pairs,
            m.recognition_errors,
            count_with_interval(m.seeds_all_correct, m.seeds)
        ),
        Target::none(),
        "beyond the paper".to_string(),
    )
}

/// "14.45 [14.22, 14.68]": a mean over the runs with its t interval.
fn mean_ci(mean: f64, sd: f64, runs: usize, digits: usize) -> String {
    match t_interval(mean, sd, runs) {
        Some(i) => format!("{} {}", format_fixed(mean, digits), i.brackets(1.0, digits)),
        None => format_fixed(mean, digits),
    }
}

/// Experimentation: states correct and value loss before and after acting, per level, with
/// intervals, and what acting did (from the intervals, `experimentation::loss_verdict`).
fn experimentation_row(h: &mut Headline<'_>, e: &ExperimentationSummary) -> Result<(), StageError> {
    let last = e.episodes;
    let parts: Vec<String> = e
        .levels
        .iter()
        .map(|l| {
            let all = |k: usize| (l.all_correct[k] * l.runs as f64).round() as usize;
            format!(
                "level {}: states correct {} → {}, value loss {} → {} (acting {} it; higher at \
                 the end in {}/{} runs), every state correct in {} → {} runs",
                l.level,
                mean_ci(l.mean_correct[0], l.sd_correct[0], l.runs, 2),
                mean_ci(l.mean_correct[last], l.sd_correct[last], l.runs, 2),
                mean_ci(l.mean_value_loss[0], l.sd_value_loss[0], l.runs, 3),
                mean_ci(l.mean_value_loss[last], l.sd_value_loss[last], l.runs, 3),
                loss_verdict(l),
                l.runs_loss_worse,
                l.runs,
                count_with_interval(all(0), l.runs),
                count_with_interval(all(last), l.runs)
            )
        })
        .collect();
    h.row(
        format!(
            "Experimentation: a policy learned on an inaccurate model, then acting ({} episodes)",
            e.episodes
        ),
        "suggested (Sec. III), not tested".to_string(),
        parts.join("; "),
        Target::none(),
        "beyond the paper (section 8); a count model of the transitions; through the \
         affordance network (the paper's mechanism: perceived trials added to its counts, the \
         model extracted again) beside it in section 8.1"
            .to_string(),
    )
}

fn build(ctx: &StageContext<'_>, title: &str) -> Result<String, StageError> {
    let paper: Option<PaperResults> = match text(ctx, "paper")? {
        None => None,
        Some(t) => Some(
            PaperResults::from_yaml(t, ctx.input_source("paper").unwrap_or("paper"))
                .map_err(|e| StageError::new(format!("input `paper`: {e}")))?,
        ),
    };
    let paper = paper.as_ref();
    let mut head = format!("# {title}\n\n");
    head.push_str(&match paper {
        Some(p) => format!(
            "A re-implementation of {} as a declarative, reproducible pipeline: every number \
             and figure below was computed by this run, with the paper's reported figures \
             beside ours.\n\n",
            p.paper
        ),
        None => "Every number and figure below was computed by this run.\n\n".to_string(),
    });
    let mut out = summary_section(ctx, paper)?;
    first_half_sections(&mut out, ctx, paper)?;
    second_half_sections(&mut out, ctx, paper)?;
    artifacts_section(&mut out, ctx)?;
    Ok(with_contents(&head, &out))
}

fn summary_table_error(e: figures::FigureError) -> StageError {
    StageError::new(format!("summary table: {e}"))
}

/// The headline: the paper's numbers beside ours, and what kind of agreement each is.
fn summary_section(
    ctx: &StageContext<'_>,
    paper: Option<&PaperResults>,
) -> Result<String, StageError> {
    let mut out = String::from("## Summary: the paper beside this run\n\n");
    out.push_str(
        "Status: **reproduced** = computed by the pipeline and in agreement with the paper; \
         **calibrated** = a parameter was set so that the result lands on the paper's \
         figure (which one is said); **chosen** = the result depends on a value the paper \
         does not give (which one, and where its sensitivity is shown). The statuses are \
         applied by code from what was set and on what (`stages/src/task/provenance.rs`); \
         Fig. 9 is *reproduced* only when both error models meet its target. The **target** \
         column is what the row is judged against and whether this run meets it; a missed \
         target makes the row **not reproduced**, whatever its status would otherwise be. \
         Rates carry Wilson 95 % intervals and means Student's t 95 % intervals \
         (`stages/src/interval.rs`). The modelling decisions behind every row are in \
         `docs/modelling.md`.\n\n",
    );
    let table = Table::new(["result", "paper", "this run", "target", "status"])
        .with_align(&[Align::Left; 5])
        .map_err(summary_table_error)?;
    let mut h = Headline { ctx, paper, table };
    headline(&mut h)?;
    out.push_str(&h.table.to_markdown());
    out.push('\n');
    Ok(out)
}

/// Sections 1–3, the first half of the paper: the affordance network, action recognition
/// and the world model extracted from the network.
fn first_half_sections(
    out: &mut String,
    ctx: &StageContext<'_>,
    paper: Option<&PaperResults>,
) -> Result<(), StageError> {
    out.push_str("## 1. Affordance network\n\n");
    figure(out, ctx, "network_svg", "Affordance network (Fig. 4)");
    section(out, ctx, "network_summary", 2)?;

    out.push_str("## 2. Action recognition\n\n");
    if let Some(p) = paper {
        out.push_str(&format!(
            "Paper ({}): \"{}\".\n\n",
            p.recognition.source, p.recognition.statement
        ));
    }
    figure(out, ctx, "recognition_svg", "Recognition error per action");
    section(out, ctx, "recognition", 2)?;
    out.push_str("### 2.1 Sensitivity to the calibrated viewpoint\n\n");
    figure(
        out,
        ctx,
        "recognition_noise_svg",
        "Recognition error against the viewpoint noise scale",
    );
    figure(
        out,
        ctx,
        "recognition_speed_svg",
        "Recognition error against the demonstrator speed scale",
    );
    section(out, ctx, "recognition_sensitivity", 3)?;

    out.push_str("## 3. World model: extracted transitions\n\n");
    section(out, ctx, "outcomes", 2)?;
    if let Some(t) = text(ctx, "projection")? {
        out.push_str(
            "Projection report (`results/transitions/projection.json`): how far the \
             projection onto row-stochastic matrices moved the estimate.\n\n",
        );
        out.push_str(&projection_table(t)?);
        out.push('\n');
    }
    figure(
        out,
        ctx,
        "fig6_svg",
        "Transition diagrams per slot and object (Fig. 6)",
    );
    Ok(())
}

/// Sections 4–8, the second half: Table I and what it leads to, Fig. 7, Fig. 9, the end to
/// end experiment and experimentation.
fn second_half_sections(
    out: &mut String,
    ctx: &StageContext<'_>,
    paper: Option<&PaperResults>,
) -> Result<(), StageError> {
    out.push_str("## 4. Table I\n\n");
    if let Some(p) = paper {
        out.push_str(&format!(
            "Paper ({}): Exp. 1: {}. Exp. 2: {}.\n\n",
            p.table1.source, p.table1.exp1, p.table1.exp2
        ));
    }
    section(out, ctx, "table1", 2)?;
    out.push_str("### 4.2 Table I over η, refine_map and pipeline seed\n\n");
    out.push_str(
        "η (the confidence in the demonstrator) and refine_map are not given by the paper; \
         η = 3 and refine_map were set by looking at Exp. 2, so Exp. 2 is *calibrated*. \
         Their effect on Table I is computed by the Table I sweep (η × refine_map × \
         pipeline seed) and shown here when it is connected; counts of pipeline seeds carry \
         Wilson 95 % intervals (e.g. 10 of 11 seeds: 62–98 %).\n\n",
    );
    figure(
        out,
        ctx,
        "table1_sweep_svg",
        "Table I pass counts over η, refine_map and pipeline seed",
    );
    section(out, ctx, "table1_sweep", 3)?;
    out.push_str("### 4.3 Undemonstrated states\n\n");
    section(out, ctx, "undemonstrated", 3)?;
    out.push_str("### 4.4 Table I and Fig. 7 under other readings of the mapping\n\n");
    out.push_str(
        "The operator's mapping from predicted effects to slot outcomes is a value the \
         paper does not give; the sweep `mapping_sensitivity` runs Table I and Fig. 7 under \
         two other readings, declared as datasets beside `datasets/recycling/task.yaml`.\n\n",
    );
    section(out, ctx, "mapping_table1", 3)?;
    section(out, ctx, "mapping_fig7", 3)?;
    section(out, ctx, "mapping_fig9", 3)?;
    out.push_str("### 4.5 Table I and Fig. 7 against γ, δ and the chain length\n\n");
    out.push_str(
        "The discount γ = 0.9, the reward grid step δ = 0.1 and the chain length of 3,000 \
         proposals are not given by the paper (*chosen*); the sweep `birl_sensitivity` runs \
         Table I and Fig. 7 at every combination of γ ∈ {0.5, 0.9, 0.99}, δ ∈ {0.05, 0.1, \
         0.5} and 300 or 3,000 proposals on the same world model.\n\n",
    );
    section(out, ctx, "birl_table1", 3)?;
    section(out, ctx, "birl_fig7", 3)?;
    section(out, ctx, "birl_fig9", 3)?;

    out.push_str("## 5. Fig. 7: the learned policy executed\n\n");
    figure(
        out,
        ctx,
        "fig7_svg",
        "Fig. 7: the learned policy executed from (Box, ball)",
    );
    section(out, ctx, "fig7", 2)?;

    out.push_str("## 6. Fig. 9: sensitivity to recognition errors\n\n");
    figure(out, ctx, "fig9_svg", "Fig. 9");
    section(out, ctx, "fig9", 2)?;
    out.push_str("### 6.1 Fig. 9 under both error models\n\n");
    figure(
        out,
        ctx,
        "fig9_models_svg",
        "Fig. 9 under the uniform and the confusion error model",
    );
    section(out, ctx, "fig9_models", 3)?;

    out.push_str("## 7. End to end: imitation from recognised demonstrations\n\n");
    section(out, ctx, "imitate", 2)?;
    section_at(out, ctx, "demonstrations", 2)?;

    out.push_str("## 8. Experimentation: improving a policy by acting (beyond the paper)\n\n");
    figure(
        out,
        ctx,
        "experimentation_correct_svg",
        "Experimentation: states correct against episodes",
    );
    figure(
        out,
        ctx,
        "experimentation_loss_svg",
        "Experimentation: value loss against episodes",
    );
    section(out, ctx, "experimentation", 2)?;
    experimentation_more_sections(out, ctx)?;
    super::report_limits::robustness_section(out, ctx)?;
    super::report_limits::limits_section(out, ctx)
}

/// Provenance: the BLAKE3 of every input the report shows.
fn artifacts_section(out: &mut String, ctx: &StageContext<'_>) -> Result<(), StageError> {
    out.push_str("## Artifacts shown\n\nBLAKE3 of the bytes of every input this report shows.\n\n");
    let mut hashes = Table::new(["input", "source", "bytes", "blake3"])
        .with_align(&[Align::Left, Align::Left, Align::Right, Align::Left])
        .map_err(summary_table_error)?;
    for spec in Report::INPUTS {
        if let Some(bytes) = ctx.inputs(spec.name)?.first() {
            hashes
                .push_row([
                    format!("`{}`", spec.name),
                    format!("`{}`", ctx.input_source(spec.name).unwrap_or("")),
                    bytes.len().to_string(),
                    format!("`{}`", Digest::of(bytes).hex()),
                ])
                .map_err(summary_table_error)?;
        }
    }
    out.push_str(&hashes.to_markdown());
    Ok(())
}

/// `head`, a table of contents of `body`'s sections (level 2, and the numbered level-3
/// subsections) linking to the ids the HTML gives them, then `body`.
pub fn with_contents(head: &str, body: &str) -> String {
    let toc_heading = "## Contents\n\n";
    let doc = format!("{head}{toc_heading}{body}");
    let mut toc = String::new();
    for (level, text, id) in figures::heading_ids(&doc) {
        let numbered = text.chars().next().is_some_and(|c| c.is_ascii_digit());
        if text == "Contents" && level == 2 {
            continue;
        }
        if level == 2 {
            toc.push_str(&format!("- [{text}](#{id})\n"));
        } else if level == 3 && numbered {
            toc.push_str(&format!("  - [{text}](#{id})\n"));
        }
    }
    format!("{head}{toc_heading}{toc}\n{body}")
}

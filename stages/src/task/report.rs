//! `report`: every result and figure of the pipeline in one Markdown and one self-contained
//! HTML report (`figures::markdown_to_html`): the affordance network, action recognition, the
//! extracted world model (outcome table and Fig. 6), Table I, Fig. 9 and the end-to-end
//! experiment, a headline table with the paper's numbers beside ours
//! (`datasets/paper/results.yaml`), and the BLAKE3 hash of every artifact it shows.
//!
//! Every input is optional, so the report also renders a partial pipeline: a section whose
//! inputs are not connected says so. The figures the report shows are also written as its
//! own outputs (a placeholder when unconnected), so that `results/report/report.md` finds
//! them beside it; the HTML embeds them.

use engine::{Digest, InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, AssetResolver, Table, format_fixed, markdown_to_html, parse_csv};
use serde::Deserialize;

use super::fig9::Fig9Summary;
use super::imitate::ImitateSummary;
use super::paper::PaperResults;
use super::table1::Table1Summary;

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

const fn input(name: &'static str, doc: &'static str) -> InputSpec {
    InputSpec {
        name,
        many: false,
        optional: true,
        doc,
    }
}

/// The figures the report shows, as (input, output file name) pairs.
const FIGURES: [(&str, &str); 4] = [
    ("network_svg", "network.svg"),
    ("recognition_svg", "recognition.svg"),
    ("fig6_svg", "fig6.svg"),
    ("fig9_svg", "fig9.svg"),
];

impl Stage for Report {
    type Params = ReportParams;
    const NAME: &'static str = "report";
    const VERSION: u32 = 1;
    const DOC: &'static str = "every result and figure in one Markdown and one self-contained HTML report, the paper's numbers beside ours, BLAKE3 of every artifact shown";
    const INPUTS: &'static [InputSpec] = &[
        input(
            "paper",
            "the paper's reported figures (datasets/paper/results.yaml)",
        ),
        input(
            "network_summary",
            "affordance network summary (learn_affordances.summary)",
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
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec {
            name: "markdown",
            file: "report.md",
            publish: true,
            doc: "the report as Markdown (figures beside it in results/report/)",
        },
        OutputSpec {
            name: "html",
            file: "report.html",
            publish: true,
            doc: "the report as one self-contained HTML file (figures embedded)",
        },
        OutputSpec {
            name: "network_svg",
            file: "network.svg",
            publish: true,
            doc: "copy of the affordance network drawing shown",
        },
        OutputSpec {
            name: "recognition_svg",
            file: "recognition.svg",
            publish: true,
            doc: "copy of the recognition plot shown",
        },
        OutputSpec {
            name: "fig6_svg",
            file: "fig6.svg",
            publish: true,
            doc: "copy of the Fig. 6 diagrams shown",
        },
        OutputSpec {
            name: "fig9_svg",
            file: "fig9.svg",
            publish: true,
            doc: "copy of the Fig. 9 plot shown",
        },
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

fn json<T: serde::de::DeserializeOwned>(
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
    let mut out = String::with_capacity(md.len() + 64);
    let mut fenced = false;
    for line in md.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
            fenced = !fenced;
        }
        let hashes = line.chars().take_while(|&c| c == '#').count();
        if !fenced && (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
            let level = (hashes + levels).min(6);
            out.push_str(&"#".repeat(level));
            out.push_str(&line[hashes..]);
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    out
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

fn section(out: &mut String, ctx: &StageContext<'_>, name: &str) -> Result<bool, StageError> {
    match text(ctx, name)? {
        Some(t) => {
            out.push_str(&demote_headings(t, 2));
            out.push('\n');
            Ok(true)
        }
        None => {
            out.push_str(&not_connected(&[name]));
            Ok(false)
        }
    }
}

fn figure(out: &mut String, ctx: &StageContext<'_>, input: &str, alt: &str) {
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

/// External-view error per action from the recognition errors CSV, for one evidence kind.
fn external_errors(csv: &str, evidence: &str) -> Result<Vec<(String, f64)>, StageError> {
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
    rows[1..]
        .iter()
        .filter(|r| {
            r.get(c).map(String::as_str) == Some("external_view")
                && r.get(e).map(String::as_str) == Some(evidence)
        })
        .map(|r| {
            let v: f64 = r[err].parse().map_err(|x| {
                StageError::new(format!(
                    "input `recognition_errors`: error `{}`: {x}",
                    r[err]
                ))
            })?;
            Ok((r[a].clone(), v))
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

fn build(ctx: &StageContext<'_>, title: &str) -> Result<String, StageError> {
    let paper: Option<PaperResults> = match text(ctx, "paper")? {
        None => None,
        Some(t) => Some(
            PaperResults::from_yaml(t, ctx.input_source("paper").unwrap_or("paper"))
                .map_err(|e| StageError::new(format!("input `paper`: {e}")))?,
        ),
    };
    let table1: Option<Table1Summary> = json(ctx, "table1_summary")?;
    let fig9: Option<Fig9Summary> = json(ctx, "fig9_summary")?;
    let imitate: Option<ImitateSummary> = json(ctx, "imitate_summary")?;

    let mut out = format!("# {title}\n\n");
    out.push_str(&match &paper {
        Some(p) => format!(
            "A re-implementation of {} as a declarative, reproducible pipeline: every number \
             and figure below was computed by this run, with the paper's reported figures \
             beside ours.\n\n",
            p.paper
        ),
        None => "Every number and figure below was computed by this run.\n\n".to_string(),
    });

    // Headline: the paper's numbers beside ours.
    out.push_str("## Summary: the paper beside this run\n\n");
    let fig = |e: figures::FigureError| StageError::new(format!("summary table: {e}"));
    let mut summary = Table::new(["result", "paper", "this run"])
        .with_align(&[Align::Left, Align::Left, Align::Left])
        .map_err(fig)?;
    let dash = || "–".to_string();
    let recognition_row = match text(ctx, "recognition_errors")? {
        Some(csv) => {
            let per = |ev: &str| -> Result<String, StageError> {
                Ok(external_errors(csv, ev)?
                    .iter()
                    .map(|(a, e)| format!("{a} {}", pct(*e)))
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
    summary
        .push_row([
            "Action recognition from an external view, error per action".to_string(),
            paper
                .as_ref()
                .map(|p| {
                    format!(
                        "{}–{} % for every action",
                        format_fixed(100.0 * p.recognition.error_rate_min, 0),
                        format_fixed(100.0 * p.recognition.error_rate_max, 0)
                    )
                })
                .unwrap_or_else(dash),
            recognition_row,
        ])
        .map_err(fig)?;
    let outcome_row = match text(ctx, "outcomes_csv")? {
        Some(csv) => match outcome_difference(csv)? {
            Some(d) => format!(
                "largest difference from the reference: {}",
                format_fixed(d, 2)
            ),
            None => "no reference columns (not the paper's task)".to_string(),
        },
        None => dash(),
    };
    summary
        .push_row([
            "World model: per-slot outcome probabilities (Fig. 6)".to_string(),
            "Fig. 6 numbers not available; reference: domain.md §3.3 (S1 on the Baltazar trials)"
                .to_string(),
            outcome_row,
        ])
        .map_err(fig)?;
    if let Some(t) = &table1 {
        for (name, e, paper_states) in [
            (
                "Table I, Exp. 1 (error-free demonstration)",
                &t.exp1,
                paper.as_ref().map(|p| p.table1.exp1_states_optimal),
            ),
            (
                "Table I, Exp. 2 (incomplete and inaccurate demonstration)",
                &t.exp2,
                paper.as_ref().map(|p| p.table1.exp2_states_matching),
            ),
        ] {
            summary
                .push_row([
                    format!("{name}: {}", e.criterion),
                    paper_states
                        .map(|s| format!("{s}/{} states", e.own.scored))
                        .unwrap_or_else(dash),
                    format!(
                        "{}/{} states at the stage seed; all states at {}/{} derived seeds",
                        e.own.matching, e.own.scored, e.seeds_passing, e.seeds
                    ),
                ])
                .map_err(fig)?;
        }
    } else {
        summary
            .push_row(["Table I".to_string(), dash(), "not in this run".to_string()])
            .map_err(fig)?;
    }
    if let Some(f) = &fig9 {
        let within: Vec<String> = f
            .rates
            .iter()
            .filter(|r| r.error_rate <= f.target_max_rate + 1e-12)
            .map(|r| {
                format!(
                    "{} % at {} %",
                    format_fixed(r.mean, 2),
                    format_fixed(100.0 * r.error_rate, 0)
                )
            })
            .collect();
        summary
            .push_row([
                format!(
                    "Fig. 9: wrong actions in the learned policy at recognition error rates ≤ {} %",
                    format_fixed(100.0 * f.target_max_rate, 0)
                ),
                paper
                    .as_ref()
                    .map(|p| {
                        format!(
                            "≈ {} % (\"{}\")",
                            p.fig9.wrong_actions_percent, p.fig9.statement
                        )
                    })
                    .unwrap_or_else(dash),
                format!(
                    "mean {} ({} trials); target ≤ {} %: {}",
                    within.join(", "),
                    f.trials,
                    f.target_percent,
                    if f.target_met { "met" } else { "not met" }
                ),
            ])
            .map_err(fig)?;
    }
    if let Some(m) = &imitate {
        summary
            .push_row([
                "End to end: policy learned from demonstrations recognised by the network".to_string(),
                "not reported (the paper's demonstrations were given as pairs)".to_string(),
                format!(
                    "optimal in {}/{} states from {} pairs with {} recognition errors; all states at {}/{} derived seeds",
                    m.correct, m.scored, m.pairs, m.recognition_errors, m.seeds_all_correct, m.seeds
                ),
            ])
            .map_err(fig)?;
    }
    out.push_str(&summary.to_markdown());
    out.push('\n');

    out.push_str("## 1. Affordance network\n\n");
    figure(&mut out, ctx, "network_svg", "Affordance network (Fig. 4)");
    section(&mut out, ctx, "network_summary")?;

    out.push_str("## 2. Action recognition\n\n");
    if let Some(p) = &paper {
        out.push_str(&format!(
            "Paper ({}): \"{}\".\n\n",
            p.recognition.source, p.recognition.statement
        ));
    }
    figure(
        &mut out,
        ctx,
        "recognition_svg",
        "Recognition error per action",
    );
    section(&mut out, ctx, "recognition")?;

    out.push_str("## 3. World model: extracted transitions\n\n");
    section(&mut out, ctx, "outcomes")?;
    if let Some(t) = text(ctx, "projection")? {
        out.push_str(&format!(
            "Projection report:\n\n```json\n{}\n```\n\n",
            t.trim_end()
        ));
    }
    figure(
        &mut out,
        ctx,
        "fig6_svg",
        "Transition diagrams per slot and object (Fig. 6)",
    );

    out.push_str("## 4. Table I\n\n");
    if let Some(p) = &paper {
        out.push_str(&format!(
            "Paper ({}): Exp. 1: {}. Exp. 2: {}.\n\n",
            p.table1.source, p.table1.exp1, p.table1.exp2
        ));
    }
    section(&mut out, ctx, "table1")?;

    out.push_str("## 5. Fig. 9: sensitivity to recognition errors\n\n");
    figure(&mut out, ctx, "fig9_svg", "Fig. 9");
    section(&mut out, ctx, "fig9")?;

    out.push_str("## 6. End to end: imitation from recognised demonstrations\n\n");
    section(&mut out, ctx, "imitate")?;
    section(&mut out, ctx, "demonstrations")?;

    // Provenance.
    out.push_str("## Artifacts shown\n\nBLAKE3 of the bytes of every input this report shows.\n\n");
    let mut hashes = Table::new(["input", "source", "bytes", "blake3"])
        .with_align(&[Align::Left, Align::Left, Align::Right, Align::Left])
        .map_err(fig)?;
    for spec in Report::INPUTS {
        if let Some(bytes) = ctx.inputs(spec.name)?.first() {
            hashes
                .push_row([
                    format!("`{}`", spec.name),
                    format!("`{}`", ctx.input_source(spec.name).unwrap_or("")),
                    bytes.len().to_string(),
                    format!("`{}`", Digest::of(bytes).hex()),
                ])
                .map_err(fig)?;
        }
    }
    out.push_str(&hashes.to_markdown());
    Ok(out)
}

//! `extract_transitions`: the task's transition model from the affordance network
//! (docs/modelling.md §4). Queries the network for every object and primitive, maps the predicted
//! effects to slot outcomes through the task's operator rules, builds `P[a][x][y]` and makes
//! it row-stochastic (`projection: normalize | qp`). Publishes the tensor, the per-slot
//! outcome table (with the reference numbers of `datasets/paper/results.yaml` beside ours when the task is the
//! paper's), the projection report and Fig. 6-style diagrams per slot and object.

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, GraphDrawing, Table, TransitionPanels, format_fixed};
use serde::{Deserialize, Serialize};
use taskmodel::{
    OutcomeSource, OutcomeTable, Projection, ProjectionReport, SlotDiagram, Task, TransitionTensor,
    extract, slot_diagrams,
};

use super::common::{read_network, read_task};
use super::paper::{OutcomeReference, PaperResults, paper_input};
use crate::effects::NetworkEffects;
use crate::outputs::{described_figure_outputs, joined};

pub struct ExtractTransitions;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExtractParams {
    /// How the raw estimate becomes row-stochastic: `normalize` or `qp` (Clarabel).
    #[serde(default = "default_projection")]
    pub projection: Projection,
    /// Extra equality constraints for `qp`, in the task file's `equalities:` form (a list of
    /// `{name, mirror: {Left: Right, ...}}` or `{name, entries: [{action, from, to}, ...]}`),
    /// for a task that does not declare them itself. Names must differ from the task's.
    #[serde(default)]
    pub equalities: Option<serde_json::Value>,
}

fn default_projection() -> Projection {
    Projection::Qp
}

/// The projection report with the settings that produced it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProjectionSummary {
    pub task: String,
    pub projection: Projection,
    pub report: ProjectionReport,
    /// Largest |row sum - 1| of the published tensor.
    pub max_row_sum_error: f64,
    /// Number of (action, state) rows.
    pub rows: usize,
}

impl Stage for ExtractTransitions {
    type Params = ExtractParams;
    const NAME: &'static str = "extract_transitions";
    const VERSION: u32 = 1;
    const DOC: &'static str = "affordance network + task -> transition tensor P[a][x][y] (normalize | qp), outcome table, projection report, Fig. 6 diagrams";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one(
            "network",
            "affordance network (bayesnet::Network JSON, from learn_affordances)",
        ),
        super::common::TASK_INPUT,
        paper_input(
            "the paper's reported figures (datasets/paper/results.yaml): reference outcome numbers beside ours",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 7>(&[
        &[
            OutputSpec::published(
                "tensor",
                "transitions.json",
                "row-stochastic P[a][x][y] with state and action names (taskmodel::TransitionTensor JSON)",
            ),
            OutputSpec::published(
                "table_md",
                "outcomes.md",
                "per-slot outcome table (removed / same / invalid per object and primitive), reference beside",
            ),
            OutputSpec::published(
                "table_csv",
                "outcomes.csv",
                "the same table, full precision, raw model mass and reference columns",
            ),
            OutputSpec::published(
                "projection",
                "projection.json",
                "how far the projection moved the raw estimate, and the declared equalities",
            ),
            OutputSpec::published(
                "dot",
                "fig6.dot",
                "Graphviz DOT, one digraph per slot and object",
            ),
        ],
        &described_figure_outputs(
            ["svg", "png"],
            ["fig6.svg", "fig6.png"],
            [
                "Fig. 6-style transition diagrams, one panel per slot and object",
                "the same diagrams as PNG (twice the SVG's size)",
            ],
        ),
    ]);

    fn run(&self, p: ExtractParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let mut task = read_task(ctx, "task")?;
        if let Some(eq) = &p.equalities {
            let text = serde_json::to_string(eq)?;
            task = task
                .with_equalities(&text, "param `equalities`")
                .map_err(StageError::from_display)?;
        }
        let network = read_network(ctx, "network")?;
        let model = NetworkEffects::new(&network).map_err(|e| ctx.input_error("network", e))?;
        let reference = PaperResults::read_input(ctx)?
            .and_then(|paper| (paper.task == task.name()).then_some(paper.outcome_table));

        let ex = extract(&task, &model, p.projection)
            .map_err(|e| StageError::new(format!("extracting `{}`: {e}", task.name())))?;
        ex.tensor
            .validate()
            .map_err(|e| StageError::new(format!("extracted tensor: {e}")))?;

        let diagrams = slot_diagrams(&task, &ex.tensor);
        let summary = ProjectionSummary {
            task: task.name().to_string(),
            projection: p.projection,
            report: ex.report.clone(),
            max_row_sum_error: ex.tensor.max_row_sum_error(),
            rows: task.actions().len() * task.num_states(),
        };
        ctx.metric("frobenius", ex.report.frobenius);
        ctx.metric("max_row_sum_error", summary.max_row_sum_error);
        ctx.output_json("tensor", &ex.tensor)?;
        let (md, csv) = outcome_tables(&task, &ex.outcomes, reference.as_ref(), &summary)?;
        ctx.output("table_md", md.into_bytes())?;
        ctx.output("table_csv", csv.into_bytes())?;
        ctx.output_json("projection", &summary)?;
        let dot: String = diagrams.iter().map(SlotDiagram::to_dot).collect();
        ctx.output("dot", dot.into_bytes())?;
        ctx.output("svg", fig6_svg(&task, &diagrams)?.into_bytes())?;
        ctx.output("png", fig6_png(&task, &diagrams)?)
    }
}

fn reference_cells(r: Option<&super::paper::OutcomeReferenceRow>) -> [String; 3] {
    match r {
        Some(r) => [r.removed, r.same, r.invalid].map(|v| format_fixed(v, 2)),
        None => ["".into(), "".into(), "".into()],
    }
}

/// The outcome table as Markdown (2 decimals, reference beside) and CSV (full precision).
pub fn outcome_tables(
    task: &Task,
    table: &OutcomeTable,
    reference: Option<&OutcomeReference>,
    summary: &ProjectionSummary,
) -> Result<(String, String), StageError> {
    let (md, csv, max_diff) = outcome_rows(task, table, reference)?;
    let r = &summary.report;
    let mut text = format!(
        "# Per-slot outcomes of the task `{}`\n\n\
         P(outcome of the acted-on slot | object, primitive) from the affordance network's \
         effect predictions through the operator's mapping (task file `outcomes:`). \
         Projection `{}`: the estimate moved by {} (Frobenius), at most {} in one entry; \
         raw row sums {}–{}; declared equalities: {} (largest spread after projection {}).\n\n",
        task.name(),
        match summary.projection {
            Projection::Normalize => "normalize",
            Projection::Qp => "qp",
        },
        sci(r.frobenius),
        sci(r.max_abs),
        format_fixed(r.raw_row_sum_min, 6),
        format_fixed(r.raw_row_sum_max, 6),
        if r.equalities.is_empty() {
            "none".to_string()
        } else {
            r.equalities.join(", ")
        },
        sci(r.max_equality_violation),
    );
    text.push_str(&md.to_markdown());
    let fixed = fixed_outcomes(task);
    if !fixed.is_empty() {
        text.push_str(&format!(
            "\n(fixed): the outcome is declared in the task file (`fixed:` under \
             `outcomes:`) instead of predicted by the affordance network: {}.\n",
            fixed.join("; ")
        ));
    }
    if let Some(reference) = reference {
        text.push_str(&format!(
            "\nReference (`ref.`): {}. Largest difference from ours: {}.\n",
            reference.source,
            format_fixed(max_diff, 2)
        ));
    }
    Ok((text, csv))
}

fn outcome_table_error(e: figures::FigureError) -> StageError {
    StageError::new(format!("outcome table: {e}"))
}

/// The table's rows as Markdown (the empty object's row last) and as CSV, and the largest
/// difference from the reference.
fn outcome_rows(
    task: &Task,
    table: &OutcomeTable,
    reference: Option<&OutcomeReference>,
) -> Result<(Table, String, f64), StageError> {
    let mut headers = vec!["object", "action", "removed", "same", "invalid"];
    if reference.is_some() {
        headers.extend(["ref. removed", "ref. same", "ref. invalid"]);
    }
    let mut align = vec![Align::Left, Align::Left];
    align.resize(headers.len(), Align::Right);
    let mut md = Table::new(headers.clone())
        .with_align(&align)
        .map_err(outcome_table_error)?;
    let mut csv = Table::new([
        "object",
        "label",
        "primitive",
        "source",
        "removed",
        "same",
        "invalid",
        "raw_removed",
        "raw_same",
        "raw_invalid",
        "ref_removed",
        "ref_same",
        "ref_invalid",
    ]);
    let mut max_diff: f64 = 0.0;
    for e in &table.entries {
        let d = e.probabilities;
        let r = reference.and_then(|r| r.get(&e.object_name, &e.primitive_name));
        if let Some(r) = r {
            for (a, b) in [
                (d.removed, r.removed),
                (d.same, r.same),
                (d.invalid, r.invalid),
            ] {
                max_diff = max_diff.max((a - b).abs());
            }
        }
        let fixed = if e.source == OutcomeSource::Fixed {
            " (fixed)"
        } else {
            ""
        };
        let mut row = vec![
            e.object_label.clone(),
            format!("{}{fixed}", e.primitive_name),
            format_fixed(d.removed, 2),
            format_fixed(d.same, 2),
            format_fixed(d.invalid, 2),
        ];
        if reference.is_some() {
            row.extend(reference_cells(r));
        }
        md.push_row(row).map_err(outcome_table_error)?;
        csv.push_row(outcome_csv_row(e, r))
            .map_err(outcome_table_error)?;
    }
    let empty = &task.objects()[task.empty_object()];
    let mut row = vec![
        format!("{} ({})", empty.label, empty.name),
        "any".to_string(),
        "–".into(),
        "1.00".into(),
        "–".into(),
    ];
    if reference.is_some() {
        row.extend(["–".into(), "1.00".into(), "–".into()]);
    }
    md.push_row(row).map_err(outcome_table_error)?;
    Ok((md, csv.to_csv(), max_diff))
}

/// One entry as a CSV row at full precision, its raw mass and the reference `r` beside.
fn outcome_csv_row(
    e: &taskmodel::OutcomeEntry,
    r: Option<&super::paper::OutcomeReferenceRow>,
) -> [String; 13] {
    let d = e.probabilities;
    let refs = r.map(|r| [r.removed, r.same, r.invalid].map(|v| v.to_string()));
    let [rr, rs, ri] = refs.unwrap_or_default();
    [
        e.object_name.clone(),
        e.object_label.clone(),
        e.primitive_name.clone(),
        match e.source {
            OutcomeSource::Network => "network".to_string(),
            OutcomeSource::Fixed => "fixed".to_string(),
        },
        d.removed.to_string(),
        d.same.to_string(),
        d.invalid.to_string(),
        e.raw.removed.to_string(),
        e.raw.same.to_string(),
        e.raw.invalid.to_string(),
        rr,
        rs,
        ri,
    ]
}

/// "tap on Ball (why)" for every outcome the task file fixes instead of the network.
fn fixed_outcomes(task: &Task) -> Vec<String> {
    task.outcome_rules()
        .iter()
        .filter(|r| matches!(r.mapping, taskmodel::OutcomeMapping::Fixed(_)))
        .map(|r| {
            let objects: Vec<&str> = r
                .objects
                .iter()
                .map(|&o| task.objects()[o].label.as_str())
                .collect();
            let mut s = format!(
                "{} on {}",
                task.primitives()[r.primitive].name,
                objects.join(", ")
            );
            if !r.note.is_empty() {
                s.push_str(&format!(" ({})", r.note));
            }
            s
        })
        .collect()
}

/// A small number in a readable form (`3.2e-9`, `0.012`).
fn sci(v: f64) -> String {
    if v == 0.0 {
        "0".to_string()
    } else if v.abs() < 1e-3 {
        format!("{v:.1e}")
    } else {
        format_fixed(v, 3)
    }
}

/// One transition drawing per slot diagram: the object, the emptied slot and the invalid
/// state; arcs between the same two nodes are merged into one arc listing every action.
pub fn diagram_drawing(d: &SlotDiagram) -> GraphDrawing {
    let groups = ["object", "empty slot", "invalid state"];
    let mut g = GraphDrawing::new(format!("{} slot: {}", d.slot, d.object_label));
    // The empty slot first (drawn on the left), so that the object's long self-loop label
    // has room on the far side.
    for i in [1, 0, 2] {
        let n = &d.nodes[i];
        g = g.node(n.id.clone(), n.label.clone(), groups[i]);
    }
    // Fixed order: by target node, then by action order within the diagram.
    for to in 0..d.nodes.len() {
        let arcs: Vec<_> = d.edges.iter().filter(|e| e.to == to).collect();
        if arcs.is_empty() {
            continue;
        }
        let label = arcs
            .iter()
            .map(|e| format!("{} {}", e.action, short_probability(e.probability)))
            .collect::<Vec<_>>()
            .join(", ");
        let weight = arcs.iter().map(|e| e.probability).fold(0.0, f64::max);
        g = g.edge_with(
            d.nodes[0].id.clone(),
            d.nodes[to].id.clone(),
            Some(label),
            Some(weight),
        );
    }
    // Both other nodes are absorbing from this slot's point of view.
    for n in &d.nodes[1..] {
        g = g.edge_with(n.id.clone(), n.id.clone(), Some("any 1".into()), Some(1.0));
    }
    g
}

/// `.51`, `1`, `.05`: two decimals without the leading zero, for compact arc labels.
fn short_probability(p: f64) -> String {
    let s = format_fixed(p, 2);
    match s.strip_prefix('0') {
        Some(rest) => rest.to_string(),
        None if s == "1.00" => "1".to_string(),
        None => s,
    }
}

/// Fig. 6 as one figure: a row per object, a column per slot (so a row is the object's two
/// mirror-image diagrams side by side), one title and one legend.
pub fn fig6_panels(task: &Task, diagrams: &[SlotDiagram]) -> TransitionPanels {
    let mut slots: Vec<&str> = Vec::new();
    let mut objects: Vec<&str> = Vec::new();
    for d in diagrams {
        if !slots.contains(&d.slot.as_str()) {
            slots.push(&d.slot);
        }
        if !objects.contains(&d.object.as_str()) {
            objects.push(&d.object);
        }
    }
    let mut panels = Vec::with_capacity(diagrams.len());
    for o in &objects {
        for sl in &slots {
            if let Some(d) = diagrams.iter().find(|d| d.object == *o && d.slot == *sl) {
                panels.push(diagram_drawing(d));
            }
        }
    }
    TransitionPanels::new(
        format!(
            "Transition diagrams per slot and object (the {} task, as in the paper's Fig. 6)",
            task.name()
        ),
        panels,
        slots.len().max(1),
    )
}

/// Fig. 6 as SVG.
pub fn fig6_svg(task: &Task, diagrams: &[SlotDiagram]) -> Result<String, StageError> {
    fig6_panels(task, diagrams)
        .render_svg()
        .map_err(|e| StageError::new(format!("Fig. 6: {e}")))
}

/// Fig. 6 as PNG at twice the natural size.
pub fn fig6_png(task: &Task, diagrams: &[SlotDiagram]) -> Result<Vec<u8>, StageError> {
    let f = fig6_panels(task, diagrams);
    let fig = |e: figures::FigureError| StageError::new(format!("Fig. 6: {e}"));
    let (w, h) = f.natural_size().map_err(fig)?;
    f.render_png(2 * w, 2 * h).map_err(fig)
}

/// The tensor of a finished extraction, re-read (for tests and other stages).
pub fn parse_tensor(bytes: &[u8]) -> Result<TransitionTensor, StageError> {
    let text = std::str::from_utf8(bytes).map_err(StageError::from_display)?;
    TransitionTensor::from_json(text).map_err(StageError::from_display)
}

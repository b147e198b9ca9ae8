//! Sweep summaries: one metric of every member of a sweep (a declared grid of overrides, see
//! `engine::plan::sweep`), aggregated over the grid keys that are not shown, as a table and as a
//! heat map over two grid keys. The `sweep_summary` kind puts such a summary into the
//! pipeline (and so into the report); `pipeline exp plot SWEEP` draws the same from the
//! experiments a `pipeline exp run` wrote.
//!
//! Nothing here knows what the metric means: a cell is the mean (or min, max, or the number
//! of members at or above a threshold) of the members that share its two key values, in
//! grid order.

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Heatmap, Table, ValueFormat, format_fixed};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::outputs::{
    described_figure_outputs, joined, output_figure, output_tables, table_outputs,
};
use std::collections::BTreeMap;

/// How the members in one cell are combined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Aggregate {
    Mean,
    Min,
    Max,
    /// The number of members whose value is at least this.
    AtLeast(f64),
}

impl Aggregate {
    /// Parses `mean`, `min`, `max` or `at-least:T` (the command line's spelling).
    pub fn parse(s: &str) -> Result<Aggregate, String> {
        match s {
            "mean" => Ok(Aggregate::Mean),
            "min" => Ok(Aggregate::Min),
            "max" => Ok(Aggregate::Max),
            _ => s
                .strip_prefix("at-least:")
                .or_else(|| s.strip_prefix("at_least:"))
                .and_then(|t| t.trim().parse::<f64>().ok())
                .map(Aggregate::AtLeast)
                .ok_or_else(|| format!("aggregate `{s}`: expected mean, min, max or at-least:T")),
        }
    }

    fn describe(self, metric: &str) -> String {
        match self {
            Aggregate::Mean => format!("mean {metric}"),
            Aggregate::Min => format!("min {metric}"),
            Aggregate::Max => format!("max {metric}"),
            Aggregate::AtLeast(t) => format!("members with {metric} ≥ {}", trim_number(t)),
        }
    }
}

/// One member's grid point and value (None: the member has no such metric).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemberValue {
    pub point: BTreeMap<String, Value>,
    pub value: Option<f64>,
}

/// One cell: the aggregate, how many members had a value, how many members fell in it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub value: Option<f64>,
    pub n: usize,
    pub of: usize,
}

/// A metric aggregated over two grid keys (`y` may be absent: one row).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid2 {
    pub x_key: String,
    pub y_key: Option<String>,
    pub x_values: Vec<Value>,
    pub y_values: Vec<Value>,
    /// `cells[row][col]`: rows are `y_values`, columns `x_values`.
    pub cells: Vec<Vec<Cell>>,
    pub aggregate: Aggregate,
}

fn text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn trim_number(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// Aggregates `members` over the keys other than `x` and `y`. Key values keep their first
/// appearance order (the grid's order).
pub fn aggregate(
    members: &[MemberValue],
    x: &str,
    y: Option<&str>,
    agg: Aggregate,
) -> Result<Grid2, String> {
    let mut x_values: Vec<Value> = Vec::new();
    let mut y_values: Vec<Value> = Vec::new();
    for m in members {
        let xv = m.point.get(x).ok_or_else(|| {
            format!(
                "grid key `{x}` is not in the sweep's points (keys: {})",
                keys(m)
            )
        })?;
        if !x_values.contains(xv) {
            x_values.push(xv.clone());
        }
        let yv = match y {
            Some(y) => m
                .point
                .get(y)
                .ok_or_else(|| {
                    format!(
                        "grid key `{y}` is not in the sweep's points (keys: {})",
                        keys(m)
                    )
                })?
                .clone(),
            None => Value::Null,
        };
        if !y_values.contains(&yv) {
            y_values.push(yv);
        }
    }
    let mut cells = Vec::with_capacity(y_values.len());
    for yv in &y_values {
        let mut row = Vec::with_capacity(x_values.len());
        for xv in &x_values {
            let inside: Vec<&MemberValue> = members
                .iter()
                .filter(|m| {
                    m.point.get(x) == Some(xv) && y.is_none_or(|y| m.point.get(y) == Some(yv))
                })
                .collect();
            let vals: Vec<f64> = inside.iter().filter_map(|m| m.value).collect();
            let value = if vals.is_empty() {
                None
            } else {
                Some(match agg {
                    // Summed in grid order: the same bits on every run.
                    Aggregate::Mean => vals.iter().sum::<f64>() / vals.len() as f64,
                    Aggregate::Min => vals.iter().copied().fold(f64::INFINITY, f64::min),
                    Aggregate::Max => vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    Aggregate::AtLeast(t) => vals.iter().filter(|&&v| v >= t).count() as f64,
                })
            };
            row.push(Cell {
                value,
                n: vals.len(),
                of: inside.len(),
            });
        }
        cells.push(row);
    }
    Ok(Grid2 {
        x_key: x.to_string(),
        y_key: y.map(str::to_string),
        x_values,
        y_values,
        cells,
        aggregate: agg,
    })
}

fn keys(m: &MemberValue) -> String {
    m.point.keys().cloned().collect::<Vec<_>>().join(", ")
}

impl Grid2 {
    fn cell_text(&self, c: &Cell, decimals: usize) -> String {
        match (c.value, self.aggregate) {
            (None, _) => "–".to_string(),
            (Some(v), Aggregate::AtLeast(_)) => format!("{}/{}", trim_number(v), c.n),
            (Some(v), _) => format_fixed(v, decimals),
        }
    }

    /// The cells as a Markdown/CSV table: one row per `y` value, one column per `x` value.
    pub fn table(&self, decimals: usize) -> Result<Table, String> {
        let mut headers = vec![format!(
            "{} \\ {}",
            self.y_key.as_deref().unwrap_or(""),
            self.x_key
        )];
        headers.extend(self.x_values.iter().map(text));
        let mut align = vec![Align::Left];
        align.extend(self.x_values.iter().map(|_| Align::Right));
        let mut t = Table::new(headers)
            .with_align(&align)
            .map_err(|e| e.to_string())?;
        for (yv, row) in self.y_values.iter().zip(&self.cells) {
            let mut cells = vec![if self.y_key.is_some() {
                text(yv)
            } else {
                "all".to_string()
            }];
            cells.extend(row.iter().map(|c| self.cell_text(c, decimals)));
            t.push_row(cells).map_err(|e| e.to_string())?;
        }
        Ok(t)
    }

    /// The heat map of the cells (empty cells drawn as 0 and printed as such).
    pub fn heatmap(&self, title: &str, metric: &str, decimals: usize) -> Heatmap {
        Heatmap {
            title: title.to_string(),
            x_label: self.x_key.clone(),
            y_label: self.y_key.clone().unwrap_or_default(),
            row_labels: self
                .y_values
                .iter()
                .map(|v| {
                    if self.y_key.is_some() {
                        text(v)
                    } else {
                        metric.to_string()
                    }
                })
                .collect(),
            col_labels: self.x_values.iter().map(text).collect(),
            values: self
                .cells
                .iter()
                .map(|r| r.iter().map(|c| c.value.unwrap_or(0.0)).collect())
                .collect(),
            value_format: match self.aggregate {
                Aggregate::AtLeast(_) => ValueFormat::Integer,
                _ => ValueFormat::Fixed(decimals),
            },
            shade_by_row_share: false,
            size: (
                (160 + 90 * self.x_values.len() as u32)
                    .max(420)
                    .max(40 + 10 * title.chars().count() as u32),
                (140 + 60 * self.y_values.len() as u32).max(300),
            ),
        }
    }

    /// What a cell holds, for captions: "members with exp2_seeds_passing ≥ 19 (of 11)".
    pub fn describe(&self, metric: &str) -> String {
        self.aggregate.describe(metric)
    }
}

/// One curve of an overlay: a name and (x, mean, standard error, how many values the mean
/// is of) points.
pub type Curve = (String, Vec<(f64, f64, f64, usize)>);

/// An overlay of curves from several experiments on one axis, as SVG and PNG bytes.
pub fn overlay(
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> Result<(Vec<u8>, Vec<u8>), String> {
    let mut chart = figures::LineChart::new(title, x_label, y_label);
    chart.legend = emptiest_corner(curves);
    let palette = figures::palette();
    for (i, (name, pts)) in curves.iter().enumerate() {
        let points = pts
            .iter()
            .map(|&(x, y, se, _)| figures::Point::with_sd(x, y, se))
            .collect();
        chart = chart.with_series(
            figures::Series::new(name.clone(), points).color(palette[i % palette.len()]),
        );
    }
    let svg = chart.render_svg().map_err(|e| e.to_string())?;
    let png = chart
        .render_png(chart.size.0, chart.size.1)
        .map_err(|e| e.to_string())?;
    Ok((svg.into_bytes(), png))
}

/// The curves of an overlay as a table, `experiment,x,mean,standard_error,n` (a sweep
/// member's name, which holds a comma, is quoted).
pub fn overlay_csv(curves: &[Curve]) -> Result<String, String> {
    let mut table = Table::new(["experiment", "x", "mean", "standard_error", "n"]);
    for (name, points) in curves {
        for &(x, mean, se, n) in points {
            let row = [
                name.clone(),
                x.to_string(),
                mean.to_string(),
                se.to_string(),
                n.to_string(),
            ];
            table.push_row(row).map_err(|e| e.to_string())?;
        }
    }
    Ok(table.to_csv())
}

/// A point of a [`Curve`] as drawn: x, y and its standard error.
type CurvePoint = (f64, f64, f64);

/// The corner of the plot the legend covers least data in: the quarter of the data's range
/// (points with their error bars) holding the fewest points, upper right first on a tie.
fn emptiest_corner(curves: &[Curve]) -> figures::LegendPosition {
    use figures::LegendPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    let pts: Vec<CurvePoint> = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|&(x, y, se, _)| (x, y, se)))
        .collect();
    let range = |f: &dyn Fn(&CurvePoint) -> (f64, f64)| {
        pts.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
                (lo.min(a), hi.max(b))
            })
    };
    let (x0, x1) = range(&|&(x, _, _)| (x, x));
    let (y0, y1) = range(&|&(_, y, se)| (y - se.abs(), y + se.abs()));
    let (xm, ym) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let count = |right: bool, upper: bool| {
        pts.iter()
            .filter(|&&(x, y, se)| {
                let in_x = if right { x >= xm } else { x <= xm };
                let in_y = if upper {
                    y + se.abs() >= ym
                } else {
                    y - se.abs() <= ym
                };
                in_x && in_y
            })
            .count()
    };
    [
        (UpperRight, count(true, true)),
        (UpperLeft, count(false, true)),
        (LowerRight, count(true, false)),
        (LowerLeft, count(false, false)),
    ]
    .into_iter()
    .min_by_key(|&(_, n)| n)
    .map_or(UpperRight, |(c, _)| c)
}

/// The `sweep_summary` kind: a sweep's members' metrics → a table of every member, a table
/// of one metric aggregated over two grid keys, and that table as a heat map.
pub struct SweepSummary;

/// Params of `sweep_summary`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSummaryParams {
    /// The sweep's name, for titles.
    pub sweep: String,
    /// The members' grid points, in grid order (`${experiments.NAME.points}`).
    pub points: Vec<BTreeMap<String, Value>>,
    /// What the sweep varies and why, one paragraph for the report.
    #[serde(default)]
    pub about: String,
    /// The stage whose metrics are read (for labels).
    pub stage: String,
    /// Metrics tabulated for every member.
    pub columns: Vec<String>,
    /// The heat map: one metric over two grid keys.
    pub heatmap: HeatmapSpec,
    /// Decimals of non-count values.
    #[serde(default = "two")]
    pub decimals: usize,
}

fn two() -> usize {
    2
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeatmapSpec {
    pub metric: String,
    pub x: String,
    #[serde(default)]
    pub y: Option<String>,
    #[serde(default = "mean")]
    pub aggregate: Aggregate,
    #[serde(default)]
    pub title: Option<String>,
}

fn mean() -> Aggregate {
    Aggregate::Mean
}

/// The `summary` output of `sweep_summary`.
#[derive(Debug, Clone, Serialize)]
pub struct SummaryDoc {
    pub sweep: String,
    pub stage: String,
    pub members: Vec<(BTreeMap<String, Value>, BTreeMap<String, f64>)>,
    pub heatmap_metric: String,
    pub grid: Grid2,
}

impl Stage for SweepSummary {
    type Params = SweepSummaryParams;
    const NAME: &'static str = "sweep_summary";
    const VERSION: u32 = 1;
    const DOC: &'static str = "a sweep's member metrics → a table per member, one metric aggregated over two grid keys as a table and a heat map";
    const INPUTS: &'static [InputSpec] = &[InputSpec::many(
        "metrics",
        "one metrics object per member, in grid order (experiments.SWEEP.STAGE.metrics)",
    )];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 5>(&[
        &table_outputs(
            (
                "summary.md",
                "the aggregated table and every member's metrics, Markdown",
            ),
            ("members.csv", "every member's grid point and metrics"),
            (
                "summary.json",
                "members, metrics and the aggregated grid, JSON",
            ),
        ),
        &described_figure_outputs(
            ["heatmap_svg", "heatmap_png"],
            ["heatmap.svg", "heatmap.png"],
            ["the aggregated metric over two grid keys", "the same, PNG"],
        ),
    ]);

    fn run(&self, p: SweepSummaryParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let metrics: Vec<BTreeMap<String, f64>> = ctx.inputs_json("metrics")?;
        if metrics.len() != p.points.len() {
            return Err(StageError::new(format!(
                "input `metrics` has {} items but `points` has {} members; wire experiments.{}.STAGE.metrics of a plain stage and ${{experiments.{}.points}}",
                metrics.len(),
                p.points.len(),
                p.sweep,
                p.sweep
            )));
        }
        let members = members_table(&p, &metrics)?;
        let values = member_values(&p, &metrics, &p.heatmap.metric);
        if values.iter().all(|v| v.value.is_none()) {
            return Err(StageError::new(format!(
                "no member has metric `{}` (stage `{}` records: {})",
                p.heatmap.metric,
                p.stage,
                metrics
                    .first()
                    .map(|m| m.keys().cloned().collect::<Vec<_>>().join(", "))
                    .unwrap_or_default()
            )));
        }
        let grid = aggregate_over_keys(&p, &values)?;
        let label = format!("{}.{}", p.stage, p.heatmap.metric);
        let title = p
            .heatmap
            .title
            .clone()
            .unwrap_or_else(|| format!("{}: {}", p.sweep, grid.describe(&label)));
        let md = markdown(&p, &metrics, &grid, &label, &members)?;
        let heat = grid.heatmap(&title, &label, p.decimals);
        let doc = SummaryDoc {
            sweep: p.sweep.clone(),
            stage: p.stage.clone(),
            members: p
                .points
                .iter()
                .cloned()
                .zip(metrics.iter().cloned())
                .collect(),
            heatmap_metric: p.heatmap.metric.clone(),
            grid,
        };
        output_tables(ctx, md, members.to_csv(), &doc)?;
        let (svg, png) = ("heatmap_svg", "heatmap_png");
        output_figure(ctx, svg, png, &heat, heat.size, StageError::from_display)
    }
}

/// Every member's grid point and the tabulated metrics (`decimals` places, whole numbers
/// without them, "–" where a member lacks one).
fn members_table(
    p: &SweepSummaryParams,
    metrics: &[BTreeMap<String, f64>],
) -> Result<Table, StageError> {
    let keys: Vec<String> = p
        .points
        .first()
        .map(|pt| pt.keys().cloned().collect())
        .unwrap_or_default();
    let mut headers: Vec<String> = keys.clone();
    headers.extend(p.columns.iter().cloned());
    let align: Vec<Align> = headers.iter().map(|_| Align::Right).collect();
    let mut members = Table::new(headers)
        .with_align(&align)
        .map_err(StageError::from_display)?;
    for (pt, m) in p.points.iter().zip(metrics) {
        let mut row: Vec<String> = keys
            .iter()
            .map(|k| pt.get(k).map(text).unwrap_or_default())
            .collect();
        row.extend(p.columns.iter().map(|c| {
            m.get(c)
                .map(|v| {
                    if v.fract() == 0.0 {
                        trim_number(*v)
                    } else {
                        format_fixed(*v, p.decimals)
                    }
                })
                .unwrap_or_else(|| "–".into())
        }));
        members.push_row(row).map_err(StageError::from_display)?;
    }
    Ok(members)
}

/// Each member's grid point with its value of `metric`.
fn member_values(
    p: &SweepSummaryParams,
    metrics: &[BTreeMap<String, f64>],
    metric: &str,
) -> Vec<MemberValue> {
    p.points
        .iter()
        .zip(metrics)
        .map(|(pt, m)| MemberValue {
            point: pt.clone(),
            value: m.get(metric).copied(),
        })
        .collect()
}

/// `values` aggregated over the heat map's grid keys.
fn aggregate_over_keys(
    p: &SweepSummaryParams,
    values: &[MemberValue],
) -> Result<Grid2, StageError> {
    aggregate(
        values,
        &p.heatmap.x,
        p.heatmap.y.as_deref(),
        p.heatmap.aggregate,
    )
    .map_err(StageError::new)
}

/// The summary: the heat map's metric aggregated, the other tabulated metrics aggregated
/// the same way, every member.
fn markdown(
    p: &SweepSummaryParams,
    metrics: &[BTreeMap<String, f64>],
    grid: &Grid2,
    label: &str,
    members: &Table,
) -> Result<String, StageError> {
    let table = grid.table(p.decimals).map_err(StageError::new)?;
    let mut md = String::new();
    md.push_str(&format!("### Sweep `{}`\n\n", p.sweep));
    if !p.about.is_empty() {
        md.push_str(p.about.trim());
        md.push_str("\n\n");
    }
    md.push_str(&format!(
        "{} members; cells: {}, over the members that share the two values.\n\n",
        p.points.len(),
        grid.describe(&format!("`{label}`"))
    ));
    md.push_str(&table.to_markdown());
    // The heat map (heatmap.svg, published beside this file) is placed by whoever shows
    // this text: the report puts it above.
    md.push('\n');
    for c in p.columns.iter().filter(|c| **c != p.heatmap.metric) {
        let vals = member_values(p, metrics, c);
        if vals.iter().all(|v| v.value.is_none()) {
            continue;
        }
        let g = aggregate_over_keys(p, &vals)?;
        md.push_str(&format!(
            "Cells: {}.\n\n{}\n",
            g.describe(&format!("`{}.{c}`", p.stage)),
            g.table(p.decimals).map_err(StageError::new)?.to_markdown()
        ));
    }
    md.push_str(&format!(
        "<details><summary>Every member ({} of them)</summary>\n\n{}\n</details>\n",
        p.points.len(),
        members.to_markdown()
    ));
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn mv(eta: i64, refine: bool, seed: i64, v: f64) -> MemberValue {
        MemberValue {
            point: [
                ("params.eta".to_string(), json!(eta)),
                ("params.refine_map".to_string(), json!(refine)),
                ("seed".to_string(), json!(seed)),
            ]
            .into(),
            value: Some(v),
        }
    }

    #[test]
    fn an_overlay_table_has_a_row_per_point_and_quotes_member_names() {
        let curves: Vec<Curve> = vec![
            (
                "baseline".into(),
                vec![(0.1, 2.5, 0.0, 1), (0.2, -1.0, 0.25, 4)],
            ),
            ("grid/scale=1,seed=2".into(), vec![(0.1, 3.0, 0.5, 2)]),
        ];
        assert_eq!(
            overlay_csv(&curves).unwrap(),
            "experiment,x,mean,standard_error,n\n\
             baseline,0.1,2.5,0,1\n\
             baseline,0.2,-1,0.25,4\n\
             \"grid/scale=1,seed=2\",0.1,3,0.5,2\n"
        );
    }

    #[test]
    fn cells_aggregate_the_hidden_keys_by_hand() {
        let ms = vec![
            mv(1, true, 1, 20.0),
            mv(1, true, 2, 18.0),
            mv(1, false, 1, 3.0),
            mv(1, false, 2, 19.0),
            mv(3, true, 1, 20.0),
            mv(3, true, 2, 20.0),
            mv(3, false, 1, 0.0),
            mv(3, false, 2, 1.0),
        ];
        let g = aggregate(
            &ms,
            "params.eta",
            Some("params.refine_map"),
            Aggregate::AtLeast(19.0),
        )
        .unwrap();
        assert_eq!(g.x_values, vec![json!(1), json!(3)]);
        assert_eq!(g.y_values, vec![json!(true), json!(false)]);
        assert_eq!(g.cells[0][0].value, Some(1.0));
        assert_eq!(g.cells[0][1].value, Some(2.0));
        assert_eq!(g.cells[1][0].value, Some(1.0));
        assert_eq!(g.cells[1][1].value, Some(0.0));
        assert_eq!(g.cells[1][1].n, 2);
        let m = aggregate(&ms, "params.eta", None, Aggregate::Mean).unwrap();
        assert_eq!(m.cells.len(), 1);
        assert_eq!(m.cells[0][0].value, Some(15.0));
        assert_eq!(m.cells[0][1].value, Some(10.25));
        let md = g.table(2).unwrap().to_markdown();
        assert!(
            md.contains("1/2") && md.contains("2/2") && md.contains("0/2"),
            "{md}"
        );
        assert!(aggregate(&ms, "nope", None, Aggregate::Mean).is_err());
        assert_eq!(
            Aggregate::parse("at-least:19").unwrap(),
            Aggregate::AtLeast(19.0)
        );
        assert!(Aggregate::parse("median").is_err());
    }
}

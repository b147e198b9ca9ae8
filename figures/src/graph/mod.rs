//! Graph drawings without Graphviz: the input types ([`GraphDrawing`], [`Node`], [`Edge`]),
//! their validation, DOT export, and the geometry and drawing helpers shared by the layered
//! DAG layout ([`layered`]) and the state-transition layout ([`transition`]).

pub mod layered;
pub mod panels;
pub mod transition;

use std::collections::{BTreeMap, BTreeSet};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};

use crate::FigureError;
use crate::chart::{Figure, Paint, draw_err, font};
use crate::style::{Rgb, palette_color};

/// A node of a drawing; `group` is its role (e.g. "action", "object feature", "effect"),
/// which decides its colour and legend entry.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Node {
    /// Unique identifier used by edges.
    pub id: String,
    /// Text drawn in the node.
    pub label: String,
    /// Role; groups are coloured by palette order of first appearance.
    pub group: String,
}

/// A directed edge with an optional label (drawn at its middle) and weight (drawn as line
/// width, e.g. an edge posterior in [0, 1]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Edge {
    /// Source node id.
    pub from: String,
    /// Target node id.
    pub to: String,
    /// Text at the edge's middle (e.g. a probability).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// Non-negative weight; widths scale with weight / max(1, largest weight).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight: Option<f64>,
}

/// Nodes and edges to draw, with a title.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphDrawing {
    /// Caption drawn above the graph.
    pub title: String,
    /// Nodes, in the order used to break ties in the layout.
    pub nodes: Vec<Node>,
    /// Directed edges.
    pub edges: Vec<Edge>,
}

impl GraphDrawing {
    /// An empty drawing.
    pub fn new(title: impl Into<String>) -> Self {
        GraphDrawing {
            title: title.into(),
            nodes: Vec::new(),
            edges: Vec::new(),
        }
    }

    /// Adds a node.
    pub fn node(
        mut self,
        id: impl Into<String>,
        label: impl Into<String>,
        group: impl Into<String>,
    ) -> Self {
        self.nodes.push(Node {
            id: id.into(),
            label: label.into(),
            group: group.into(),
        });
        self
    }

    /// Adds an edge without label or weight.
    pub fn edge(self, from: impl Into<String>, to: impl Into<String>) -> Self {
        self.edge_with(from, to, None, None)
    }

    /// Adds an edge with optional label and weight.
    pub fn edge_with(
        mut self,
        from: impl Into<String>,
        to: impl Into<String>,
        label: Option<String>,
        weight: Option<f64>,
    ) -> Self {
        self.edges.push(Edge {
            from: from.into(),
            to: to.into(),
            label,
            weight,
        });
        self
    }

    /// Group names in order of first appearance among the nodes.
    pub fn groups(&self) -> Vec<&str> {
        let mut seen = BTreeSet::new();
        let mut out = Vec::new();
        for n in &self.nodes {
            if seen.insert(n.group.as_str()) {
                out.push(n.group.as_str());
            }
        }
        out
    }

    /// The colour of a group (palette by first appearance).
    pub fn group_color(&self, group: &str) -> Rgb {
        let i = self.groups().iter().position(|g| *g == group).unwrap_or(0);
        palette_color(i)
    }

    /// Graphviz DOT text of the same graph: nodes filled by group colour, edge labels, and
    /// edge weights as `penwidth` (plus a `weight` comment attribute for tools).
    pub fn to_dot(&self) -> String {
        let mut out = format!("digraph {} {{\n", dot_quote(&self.title));
        out.push_str(&format!(
            "  graph [label={}, labelloc=t, fontname=\"DejaVu Sans\"];\n",
            dot_quote(&self.title)
        ));
        out.push_str(
            "  node [shape=box, style=\"rounded,filled\", fontname=\"DejaVu Sans\"];\n  edge [fontname=\"DejaVu Sans\"];\n",
        );
        for group in self.groups() {
            out.push_str(&format!("  // group {}\n", dot_quote(group)));
            let color = self.group_color(group);
            for n in self.nodes.iter().filter(|n| n.group == group) {
                out.push_str(&format!(
                    "  {} [label={}, fillcolor=\"{}\", color=\"{}\"];\n",
                    dot_quote(&n.id),
                    dot_quote(&n.label),
                    color.lighten(0.72).hex(),
                    color.hex()
                ));
            }
        }
        let max_w = max_weight(&self.edges);
        for e in &self.edges {
            let mut attrs = Vec::new();
            if let Some(l) = &e.label {
                attrs.push(format!("label={}", dot_quote(l)));
            }
            if let Some(w) = e.weight {
                attrs.push(format!("penwidth={:.2}", edge_width(Some(w), max_w)));
                attrs.push(format!("weight_value=\"{w}\""));
            }
            let attrs = if attrs.is_empty() {
                String::new()
            } else {
                format!(" [{}]", attrs.join(", "))
            };
            out.push_str(&format!(
                "  {} -> {}{attrs};\n",
                dot_quote(&e.from),
                dot_quote(&e.to)
            ));
        }
        out.push_str("}\n");
        out
    }

    /// Checks ids, edge endpoints and weights; returns node index by id.
    pub(crate) fn index(&self) -> Result<BTreeMap<&str, usize>, FigureError> {
        let bad = |reason: String| FigureError::InvalidGraph {
            title: self.title.clone(),
            reason,
        };
        let mut index = BTreeMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if n.id.is_empty() {
                return Err(bad(format!(
                    "node {i} has an empty id; every node needs one"
                )));
            }
            if index.insert(n.id.as_str(), i).is_some() {
                return Err(bad(format!(
                    "node id \"{}\" is used twice; ids must be unique",
                    n.id
                )));
            }
        }
        let mut seen = BTreeSet::new();
        for (i, e) in self.edges.iter().enumerate() {
            for end in [&e.from, &e.to] {
                if !index.contains_key(end.as_str()) {
                    return Err(bad(format!(
                        "edge {i} ({} -> {}) names unknown node \"{end}\"; known nodes: {}",
                        e.from,
                        e.to,
                        self.nodes
                            .iter()
                            .map(|n| n.id.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
            }
            if let Some(w) = e.weight
                && (!w.is_finite() || w < 0.0)
            {
                return Err(bad(format!(
                    "edge {i} ({} -> {}) has weight {w}; weights must be finite and >= 0",
                    e.from, e.to
                )));
            }
            if !seen.insert((e.from.as_str(), e.to.as_str())) {
                return Err(bad(format!(
                    "edge {} -> {} appears twice; merge the two into one edge",
                    e.from, e.to
                )));
            }
        }
        Ok(index)
    }
}

/// A [`GraphDrawing`] seen as a layered DAG [`Figure`] (for code that handles all figures
/// alike).
#[derive(Debug, Clone, Copy)]
pub struct DagView<'a>(pub &'a GraphDrawing);

/// A [`GraphDrawing`] seen as a state-transition [`Figure`].
#[derive(Debug, Clone, Copy)]
pub struct TransitionView<'a>(pub &'a GraphDrawing);

impl Figure for DagView<'_> {
    fn render_svg(&self) -> Result<String, FigureError> {
        self.0.render_dag_svg()
    }
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        self.0.render_dag_png(width, height)
    }
}

impl Figure for TransitionView<'_> {
    fn render_svg(&self) -> Result<String, FigureError> {
        self.0.render_transition_svg()
    }
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        self.0.render_transition_png(width, height)
    }
}

fn dot_quote(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => {}
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

pub(crate) fn max_weight(edges: &[Edge]) -> f64 {
    edges.iter().filter_map(|e| e.weight).fold(1.0f64, f64::max)
}

/// Stroke width in natural pixels: 1.6 without weight, 1 to 4 with weight.
pub(crate) fn edge_width(weight: Option<f64>, max_w: f64) -> f64 {
    match weight {
        None => 1.6,
        Some(w) => 1.0 + 3.0 * (w / max_w).clamp(0.0, 1.0),
    }
}

// Trigonometry goes through `libm` so that drawings, which are hashed artifacts, come out
// bit-identical on every platform's maths library.

/// A point or vector in layout units (natural pixels, y down).
pub(crate) type P = (f64, f64);

pub(crate) fn sub(a: P, b: P) -> P {
    (a.0 - b.0, a.1 - b.1)
}
pub(crate) fn add(a: P, b: P) -> P {
    (a.0 + b.0, a.1 + b.1)
}
pub(crate) fn mul(a: P, k: f64) -> P {
    (a.0 * k, a.1 * k)
}
pub(crate) fn norm(a: P) -> f64 {
    libm::hypot(a.0, a.1)
}
pub(crate) fn unit(a: P) -> P {
    let n = norm(a);
    if n > 0.0 { mul(a, 1.0 / n) } else { (0.0, 1.0) }
}
/// `a` turned 90° counter-clockwise on screen (y down).
pub(crate) fn perp(a: P) -> P {
    (a.1, -a.0)
}
pub(crate) fn rotate(a: P, angle: f64) -> P {
    let (s, c) = (libm::sin(angle), libm::cos(angle));
    (a.0 * c - a.1 * s, a.0 * s + a.1 * c)
}

/// Samples a cubic Bézier curve at `n + 1` evenly spaced parameters.
pub(crate) fn cubic(p0: P, c1: P, c2: P, p3: P, n: usize) -> Vec<P> {
    (0..=n)
        .map(|i| {
            let t = i as f64 / n as f64;
            let u = 1.0 - t;
            let w = [u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t];
            (
                w[0] * p0.0 + w[1] * c1.0 + w[2] * c2.0 + w[3] * p3.0,
                w[0] * p0.1 + w[1] * c1.1 + w[2] * c2.1 + w[3] * p3.1,
            )
        })
        .collect()
}

/// A smooth curve through `points` (Catmull–Rom turned into cubic Béziers); two points give
/// a straight segment.
pub(crate) fn smooth_through(points: &[P], samples_per_segment: usize) -> Vec<P> {
    if points.len() <= 2 {
        return points.to_vec();
    }
    let mut out = vec![points[0]];
    for i in 0..points.len() - 1 {
        let p0 = points[i.saturating_sub(1)];
        let p1 = points[i];
        let p2 = points[i + 1];
        let p3 = points[(i + 2).min(points.len() - 1)];
        let c1 = add(p1, mul(sub(p2, p0), 1.0 / 6.0));
        let c2 = sub(p2, mul(sub(p3, p1), 1.0 / 6.0));
        out.extend(
            cubic(p1, c1, c2, p2, samples_per_segment)
                .into_iter()
                .skip(1),
        );
    }
    out
}

/// Cuts a polyline where it leaves the start shape and where it enters the end shape
/// (boundary found by bisection), so that lines meet node outlines instead of centres.
pub(crate) fn trim(
    points: &[P],
    inside_start: impl Fn(P) -> bool,
    inside_end: impl Fn(P) -> bool,
) -> Vec<P> {
    let boundary = |a: P, b: P, inside: &dyn Fn(P) -> bool| {
        // a is inside, b outside.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..30 {
            let mid = 0.5 * (lo + hi);
            if inside(add(a, mul(sub(b, a), mid))) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        add(a, mul(sub(b, a), hi))
    };
    let mut pts = points.to_vec();
    if let Some(i) = (0..pts.len().saturating_sub(1))
        .find(|&i| inside_start(pts[i]) && !inside_start(pts[i + 1]))
    {
        let b = boundary(pts[i], pts[i + 1], &inside_start);
        pts.drain(..=i);
        pts.insert(0, b);
    }
    if let Some(i) = (1..pts.len())
        .rev()
        .find(|&i| inside_end(pts[i]) && !inside_end(pts[i - 1]))
    {
        let b = boundary(pts[i], pts[i - 1], &inside_end);
        pts.truncate(i);
        pts.push(b);
    }
    pts
}

/// The point halfway along a polyline, and the direction there.
pub(crate) fn midpoint(points: &[P]) -> (P, P) {
    along_with_direction(points, 0.5)
}

/// The point at `fraction` of a polyline's length.
pub(crate) fn along(points: &[P], fraction: f64) -> P {
    along_with_direction(points, fraction).0
}

fn along_with_direction(points: &[P], fraction: f64) -> (P, P) {
    let total: f64 = points.windows(2).map(|w| norm(sub(w[1], w[0]))).sum();
    let mut left = total * fraction.clamp(0.0, 1.0);
    for w in points.windows(2) {
        let len = norm(sub(w[1], w[0]));
        if len >= left && len > 0.0 {
            return (
                add(w[0], mul(sub(w[1], w[0]), left / len)),
                unit(sub(w[1], w[0])),
            );
        }
        left -= len;
    }
    (points.first().copied().unwrap_or((0.0, 0.0)), (1.0, 0.0))
}

/// Outline of a rounded rectangle centred at `c`.
pub(crate) fn rounded_rect(c: P, w: f64, h: f64, r: f64) -> Vec<P> {
    let r = r.min(w / 2.0).min(h / 2.0);
    let (hw, hh) = (w / 2.0 - r, h / 2.0 - r);
    let corners = [
        (hw, -hh, -90.0f64),
        (hw, hh, 0.0),
        (-hw, hh, 90.0),
        (-hw, -hh, 180.0),
    ];
    let mut out = Vec::new();
    for (dx, dy, start) in corners {
        for k in 0..=4 {
            let a = (start + 22.5 * k as f64).to_radians();
            out.push((c.0 + dx + r * libm::cos(a), c.1 + dy + r * libm::sin(a)));
        }
    }
    out
}

/// Outline of an ellipse centred at `c`.
pub(crate) fn ellipse(c: P, rx: f64, ry: f64) -> Vec<P> {
    (0..48)
        .map(|k| {
            let a = (k as f64 * 7.5).to_radians();
            (c.0 + rx * libm::cos(a), c.1 + ry * libm::sin(a))
        })
        .collect()
}

/// Width and height of `text` in natural pixels at font size `size`.
pub(crate) fn text_size(text: &str, size: f64) -> Result<(f64, f64), FigureError> {
    let (w, h) = font(size, 1.0)
        .box_size(text)
        .map_err(|e| FigureError::Font(e.to_string()))?;
    Ok((f64::from(w), f64::from(h)))
}

/// Draws in layout units onto a plotters area: `scale` and `offset` map layout to pixels.
pub(crate) struct Pen<'a, DB: DrawingBackend> {
    pub area: &'a DrawingArea<DB, Shift>,
    pub scale: f64,
    pub offset: P,
    pub figure: String,
}

/// A drawing computed in layout units (natural pixels) before painting: the graph
/// figures' painters, which share their [`Paint`] through [`Fitted`].
pub(crate) trait Laid {
    /// E.g. "graph drawing \"title\"", used in error messages.
    fn figure_name(&self) -> String;
    /// Width and height of the layout.
    fn extent(&self) -> (f64, f64);
    /// Draws the layout with `pen`, which maps layout units onto the root area.
    fn draw<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), FigureError>;
}

/// Paints a [`Laid`] drawing at its natural size, or scaled uniformly to fit and centred.
pub(crate) struct Fitted<L>(pub L);

impl<L: Laid> Paint for Fitted<L> {
    fn figure_name(&self) -> String {
        self.0.figure_name()
    }

    fn natural_size(&self) -> (u32, u32) {
        let (w, h) = self.0.extent();
        (w as u32, h as u32)
    }

    fn validate(&self) -> Result<(), FigureError> {
        Ok(())
    }

    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _scale: f64,
    ) -> Result<(), FigureError> {
        let pen = Pen::fitted(root, self.0.extent(), self.0.figure_name())?;
        self.0.draw(&pen)
    }
}

/// Uniform scale and centring offset that fit a `natural` canvas into the root area.
pub(crate) fn fit(root_dim: (u32, u32), natural: (f64, f64)) -> (f64, P) {
    let (w, h) = (f64::from(root_dim.0), f64::from(root_dim.1));
    let s = (w / natural.0).min(h / natural.1);
    (s, ((w - natural.0 * s) / 2.0, (h - natural.1 * s) / 2.0))
}

impl<'a, DB: DrawingBackend> Pen<'a, DB> {
    /// Whitens `root` and returns a pen that draws a `natural`-sized layout into it, scaled
    /// uniformly to fit and centred.
    pub(crate) fn fitted(
        root: &'a DrawingArea<DB, Shift>,
        natural: (f64, f64),
        figure: String,
    ) -> Result<Self, FigureError> {
        root.fill(&WHITE).map_err(draw_err(&figure))?;
        let (scale, offset) = fit(root.dim_in_pixel(), natural);
        Ok(Pen {
            area: root,
            scale,
            offset,
            figure,
        })
    }
}

impl<DB: DrawingBackend> Pen<'_, DB> {
    fn px(&self, p: P) -> (i32, i32) {
        (
            (self.offset.0 + p.0 * self.scale).round() as i32,
            (self.offset.1 + p.1 * self.scale).round() as i32,
        )
    }

    fn stroke(&self, w: f64) -> u32 {
        (w * self.scale).round().max(1.0) as u32
    }

    pub fn fill(&self, outline: &[P], color: Rgb) -> Result<(), FigureError> {
        let pts: Vec<(i32, i32)> = outline.iter().map(|&p| self.px(p)).collect();
        self.area
            .draw(&Polygon::new(pts, color.to_plotters().filled()))
            .map_err(draw_err(&self.figure))
    }

    pub fn line(&self, points: &[P], color: Rgb, width: f64) -> Result<(), FigureError> {
        let pts: Vec<(i32, i32)> = points.iter().map(|&p| self.px(p)).collect();
        self.area
            .draw(&PathElement::new(
                pts,
                color.to_plotters().stroke_width(self.stroke(width)),
            ))
            .map_err(draw_err(&self.figure))
    }

    pub fn closed(&self, outline: &[P], color: Rgb, width: f64) -> Result<(), FigureError> {
        let mut pts = outline.to_vec();
        if let Some(&first) = outline.first() {
            pts.push(first);
        }
        self.line(&pts, color, width)
    }

    /// A dashed closed outline.
    pub fn dashed(
        &self,
        outline: &[P],
        color: Rgb,
        width: f64,
        dash: f64,
    ) -> Result<(), FigureError> {
        let mut pts = outline.to_vec();
        if let Some(&first) = outline.first() {
            pts.push(first);
        }
        for w in pts.windows(2) {
            let len = norm(sub(w[1], w[0]));
            let steps = (len / dash).floor().max(1.0) as usize;
            for k in (0..steps).step_by(2) {
                let a = add(w[0], mul(sub(w[1], w[0]), k as f64 / steps as f64));
                let b = add(
                    w[0],
                    mul(sub(w[1], w[0]), ((k + 1) as f64 / steps as f64).min(1.0)),
                );
                self.line(&[a, b], color, width)?;
            }
        }
        Ok(())
    }

    pub fn text(
        &self,
        text: &str,
        at: P,
        size: f64,
        color: Rgb,
        h: HPos,
        v: VPos,
    ) -> Result<(), FigureError> {
        let style = font(size, self.scale)
            .color(&color.to_plotters())
            .pos(Pos::new(h, v));
        self.area
            .draw(&Text::new(text.to_string(), self.px(at), style))
            .map_err(draw_err(&self.figure))
    }

    /// A polyline ending in a filled arrowhead at its last point.
    pub fn arrow(&self, points: &[P], color: Rgb, width: f64) -> Result<(), FigureError> {
        panels::arrow(self, points, color, width)
    }

    /// Text on a white rounded background (edge labels).
    pub fn boxed_label(&self, text: &str, at: P, size: f64) -> Result<(), FigureError> {
        panels::boxed_label(self, text, at, size)
    }
}

/// Width of the legend row drawn by [`panels::legend`].
pub(crate) fn legend_width(groups: &[(String, Rgb)]) -> Result<f64, FigureError> {
    let mut w = 0.0;
    for (name, _) in groups {
        w += 24.0 + text_size(name, 14.0)?.0 + 22.0;
    }
    Ok(w - 22.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trim_stops_at_the_shape_boundaries() {
        let line = vec![(0.0, 0.0), (100.0, 0.0)];
        let t = trim(
            &line,
            |p| p.0.abs() <= 10.0 && p.1.abs() <= 10.0,
            |p| (p.0 - 100.0).abs() <= 20.0 && p.1.abs() <= 10.0,
        );
        assert_eq!(t.len(), 2);
        assert!((t[0].0 - 10.0).abs() < 1e-6, "{t:?}");
        assert!((t[1].0 - 80.0).abs() < 1e-6, "{t:?}");
    }

    #[test]
    fn smooth_curve_passes_through_its_points() {
        let pts = [(0.0, 0.0), (50.0, 40.0), (0.0, 80.0)];
        let c = smooth_through(&pts, 8);
        for p in pts {
            assert!(c.iter().any(|q| norm(sub(*q, p)) < 1e-9), "{p:?} missing");
        }
    }

    #[test]
    fn dot_escapes_and_lists_everything() {
        let g = GraphDrawing::new("say \"hi\"")
            .node("A", "Action", "action")
            .node("V", "Obj\\Vel", "effect")
            .edge_with("A", "V", Some("0.9".into()), Some(0.9));
        let dot = g.to_dot();
        assert!(dot.starts_with("digraph \"say \\\"hi\\\"\" {"), "{dot}");
        assert!(dot.contains("\"V\" [label=\"Obj\\\\Vel\""), "{dot}");
        assert!(
            dot.contains("\"A\" -> \"V\" [label=\"0.9\", penwidth=3.70"),
            "{dot}"
        );
        assert!(dot.trim_end().ends_with('}'));
    }

    #[test]
    fn validation_names_the_problem() {
        let g = GraphDrawing::new("t").node("A", "A", "g").edge("A", "B");
        let e = g.index().unwrap_err().to_string();
        assert!(e.contains("unknown node \"B\""), "{e}");
        let g = GraphDrawing::new("t")
            .node("A", "A", "g")
            .node("A", "A2", "g");
        assert!(g.index().unwrap_err().to_string().contains("used twice"));
    }
}

//! State-transition diagrams in the manner of the paper's Fig. 6: a few states (e.g. "Box",
//! "Empty", "Invalid") as ellipses on a circle (the first state on the left, the others
//! fanned out clockwise), arcs labelled with probabilities, a pair of opposite arcs bent
//! apart, and self-loops drawn as loops pointing away from the diagram's centre.

use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use super::{
    Fitted, GraphDrawing, Laid, P, Pen, add, cubic, legend_width, midpoint, mul, norm, perp,
    rotate, sub, text_size, trim, unit,
};
use crate::FigureError;
use crate::chart::{png_of, svg_of};
use crate::style::{Rgb, ensure_fonts};

pub(crate) const STATE_FONT: f64 = 15.0;
const RY: f64 = 24.0;
pub(crate) const MARGIN: f64 = 20.0;
const TITLE_H: f64 = 40.0;
pub(crate) const LEGEND_H: f64 = 36.0;
const LOOP_REACH: f64 = 52.0;
pub(crate) const LABEL_FONT: f64 = 13.0;
pub(crate) const TITLE_FONT: f64 = 19.0;

/// Where a state went (ellipse centre and radii, natural pixels).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatePlacement {
    /// The node's id.
    pub id: String,
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Horizontal radius.
    pub rx: f64,
    /// Vertical radius.
    pub ry: f64,
}

/// The computed state-diagram layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateLayout {
    /// One entry per input node, in input order.
    pub states: Vec<StatePlacement>,
    /// Canvas width.
    pub width: f64,
    /// Canvas height.
    pub height: f64,
}

/// One edge's drawable geometry.
pub(crate) struct Arc {
    pub path: Vec<P>,
    pub label_at: P,
}

fn inside_ellipse(s: &StatePlacement) -> impl Fn(P) -> bool + '_ {
    move |p: P| {
        let dx = (p.0 - s.x) / (s.rx + 2.0);
        let dy = (p.1 - s.y) / (s.ry + 2.0);
        dx * dx + dy * dy <= 1.0
    }
}

impl GraphDrawing {
    /// Places the states; arcs are routed when drawing.
    pub fn state_layout(&self) -> Result<StateLayout, FigureError> {
        self.state_layout_with(true)
    }

    /// [`Self::state_layout`] with or without room for the legend row.
    pub(crate) fn state_layout_with(&self, with_legend: bool) -> Result<StateLayout, FigureError> {
        ensure_fonts()?;
        self.index()?;
        let n = self.nodes.len();
        if n == 0 {
            return Err(FigureError::InvalidGraph {
                title: self.title.clone(),
                reason: "no states to draw; add at least one node".to_string(),
            });
        }
        let mut rx = Vec::with_capacity(n);
        for node in &self.nodes {
            rx.push((text_size(&node.label, STATE_FONT)?.0 / 2.0 + 16.0).max(RY + 8.0));
        }
        let widest = rx.iter().copied().fold(0.0, f64::max);
        // Room between neighbours for an arc and its label.
        let (radius, start) = match n {
            1 => (0.0, 0.0),
            2 => (widest + 110.0, std::f64::consts::PI),
            _ => {
                let chord = 2.0 * widest + 120.0;
                (
                    chord / (2.0 * libm::sin(std::f64::consts::PI / n as f64)),
                    std::f64::consts::PI,
                )
            }
        };
        let centres: Vec<P> = (0..n)
            .map(|i| {
                let a = start + 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                // y down: adding the angle turns clockwise on screen.
                (radius * libm::cos(a), radius * libm::sin(a))
            })
            .collect();
        let mut states: Vec<StatePlacement> = self
            .nodes
            .iter()
            .zip(centres)
            .zip(&rx)
            .map(|((node, c), &rx)| StatePlacement {
                id: node.id.clone(),
                x: c.0,
                y: c.1,
                rx,
                ry: RY,
            })
            .collect();
        // Bounding box of states, arcs and labels, then shift into the canvas.
        let arcs = self.arcs(&states)?;
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut grow = |a: P, b: P| {
            lo = (lo.0.min(a.0), lo.1.min(a.1));
            hi = (hi.0.max(b.0), hi.1.max(b.1));
        };
        for s in &states {
            grow((s.x - s.rx, s.y - s.ry), (s.x + s.rx, s.y + s.ry));
        }
        for (arc, e) in arcs.iter().zip(&self.edges) {
            for &p in &arc.path {
                grow(p, p);
            }
            if let Some(l) = &e.label {
                let (w, h) = text_size(l, LABEL_FONT)?;
                grow(
                    (
                        arc.label_at.0 - w / 2.0 - 4.0,
                        arc.label_at.1 - h / 2.0 - 2.0,
                    ),
                    (
                        arc.label_at.0 + w / 2.0 + 4.0,
                        arc.label_at.1 + h / 2.0 + 2.0,
                    ),
                );
            }
        }
        let top = MARGIN + if self.title.is_empty() { 0.0 } else { TITLE_H };
        let title_w = text_size(&self.title, 19.0)?.0;
        let legend = if with_legend {
            self.legend_groups_for_states()
        } else {
            Vec::new()
        };
        let legend_w = legend_width(&legend)?;
        let content_w = hi.0 - lo.0;
        let width = content_w.max(title_w).max(legend_w) + 2.0 * MARGIN;
        let dx = MARGIN + (width - 2.0 * MARGIN - content_w) / 2.0 - lo.0;
        let dy = top - lo.1;
        for s in &mut states {
            s.x += dx;
            s.y += dy;
        }
        let height = top
            + (hi.1 - lo.1)
            + if legend.is_empty() {
                0.0
            } else {
                LEGEND_H + 10.0
            }
            + MARGIN;
        Ok(StateLayout {
            states,
            width: width.ceil(),
            height: height.ceil(),
        })
    }

    pub(crate) fn legend_groups_for_states(&self) -> Vec<(String, Rgb)> {
        let groups = self.groups();
        if groups.len() < 2 {
            return Vec::new();
        }
        groups
            .iter()
            .map(|g| (g.to_string(), self.group_color(g)))
            .collect()
    }

    /// Geometry of every edge for the given placements.
    pub(crate) fn arcs(&self, states: &[StatePlacement]) -> Result<Vec<Arc>, FigureError> {
        let index = self.index()?;
        let centroid = {
            let n = states.len() as f64;
            (
                states.iter().map(|s| s.x).sum::<f64>() / n,
                states.iter().map(|s| s.y).sum::<f64>() / n,
            )
        };
        let mut arcs = Vec::with_capacity(self.edges.len());
        for e in &self.edges {
            let (a, b) = (index[e.from.as_str()], index[e.to.as_str()]);
            let (sa, sb) = (&states[a], &states[b]);
            let (ca, cb) = ((sa.x, sa.y), (sb.x, sb.y));
            if a == b {
                // Loop away from the centre (upwards for a lone state).
                let out = if norm(sub(ca, centroid)) > 1e-9 {
                    unit(sub(ca, centroid))
                } else {
                    (0.0, -1.0)
                };
                let reach = sa.rx.max(sa.ry) * 0.6 + LOOP_REACH;
                let c1 = add(ca, mul(rotate(out, -0.55), reach * 1.5));
                let c2 = add(ca, mul(rotate(out, 0.55), reach * 1.5));
                let curve = cubic(ca, c1, c2, ca, 48);
                let inside = inside_ellipse(sa);
                // Trim both ends against the same ellipse: drop the leading and trailing
                // samples inside it.
                let first_out = curve.iter().position(|&p| !inside(p)).unwrap_or(0);
                let last_out = curve
                    .iter()
                    .rposition(|&p| !inside(p))
                    .unwrap_or(curve.len() - 1);
                let mut path = vec![curve[first_out.saturating_sub(1)]];
                path.extend_from_slice(&curve[first_out..=last_out]);
                path.push(curve[(last_out + 1).min(curve.len() - 1)]);
                let path = trim(&path, &inside, &inside);
                let apex = curve[24];
                let label_at = add(apex, mul(out, 12.0));
                arcs.push(Arc { path, label_at });
                continue;
            }
            let reverse = self.edges.iter().any(|f| f.from == e.to && f.to == e.from);
            let d = sub(cb, ca);
            let bend = if reverse { 0.18 } else { 0.0 };
            // Bend to the right of the direction of travel, so opposite arcs separate.
            let ctrl = add(mul(add(ca, cb), 0.5), mul(perp(unit(d)), -bend * norm(d)));
            let curve: Vec<P> = (0..=32)
                .map(|i| {
                    let t = i as f64 / 32.0;
                    let u = 1.0 - t;
                    add(add(mul(ca, u * u), mul(ctrl, 2.0 * u * t)), mul(cb, t * t))
                })
                .collect();
            let path = trim(&curve, inside_ellipse(sa), inside_ellipse(sb));
            let (mid, dir) = midpoint(&path);
            let side = if reverse { -1.0 } else { 1.0 };
            let label_at = add(mid, mul(perp(dir), 13.0 * side));
            arcs.push(Arc { path, label_at });
        }
        Ok(arcs)
    }

    /// SVG of the state-transition diagram at its natural size.
    pub fn render_transition_svg(&self) -> Result<String, FigureError> {
        svg_of(&self.state_painter()?)
    }

    /// PNG of the state-transition diagram, scaled uniformly to fit and centred.
    pub fn render_transition_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(&self.state_painter()?, width, height)
    }

    fn state_painter(&self) -> Result<Fitted<StatePainter<'_>>, FigureError> {
        Ok(Fitted(StatePainter {
            graph: self,
            layout: self.state_layout()?,
        }))
    }
}

struct StatePainter<'a> {
    graph: &'a GraphDrawing,
    layout: StateLayout,
}

impl Laid for StatePainter<'_> {
    fn figure_name(&self) -> String {
        format!("transition diagram \"{}\"", self.graph.title)
    }

    fn extent(&self) -> (f64, f64) {
        (self.layout.width, self.layout.height)
    }

    fn draw<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), FigureError> {
        super::panels::draw_diagram(pen, self.graph, &self.layout, true)
    }
}

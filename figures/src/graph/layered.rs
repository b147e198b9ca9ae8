//! Layered drawing of a DAG (a Bayesian network in the manner of the paper's Fig. 4):
//! rank = longest path from the roots, long edges routed through dummy points, crossings
//! reduced by barycentre sweeps (the best ordering seen is kept), x positions by repeated
//! least-squares placement towards neighbours under ordering and spacing constraints
//! (isotonic regression), isolated nodes shown apart in a dashed box. Deterministic: all
//! ties are broken by input order.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use serde::{Deserialize, Serialize};

use super::panels::legend;
use super::{
    Fitted, GraphDrawing, Laid, P, Pen, along, edge_width, legend_width, max_weight, midpoint,
    rounded_rect, smooth_through, text_size, trim,
};
use crate::FigureError;
use crate::chart::{png_of, svg_of};
use crate::style::{ANNOTATION_GREY, Rgb, ensure_fonts};

const NODE_FONT: f64 = 15.0;
const PAD_X: f64 = 14.0;
const NODE_H: f64 = 38.0;
const NODE_SEP: f64 = 30.0;
const DUMMY_W: f64 = 16.0;
const RANK_SEP: f64 = 78.0;
const MARGIN: f64 = 20.0;
const TITLE_H: f64 = 40.0;
const LEGEND_H: f64 = 36.0;
const ISOLATED_GAP: f64 = 48.0;

/// Where a node went.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlacedNode {
    /// The node's id.
    pub id: String,
    /// Layer (0 = roots); isolated nodes have rank 0 and `isolated = true`.
    pub rank: usize,
    /// Position within its layer, left to right (or top to bottom among isolated nodes).
    pub order: usize,
    /// Centre x, natural pixels.
    pub x: f64,
    /// Centre y, natural pixels.
    pub y: f64,
    /// Box width.
    pub width: f64,
    /// Box height.
    pub height: f64,
    /// The node has no edges and is drawn apart.
    pub isolated: bool,
}

/// How an edge is routed: node centre, one point per intermediate layer, node centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoutedEdge {
    /// Source id.
    pub from: String,
    /// Target id.
    pub to: String,
    /// Route points, natural pixels.
    pub points: Vec<(f64, f64)>,
}

/// The computed layered layout (natural pixel units, y down).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LayeredLayout {
    /// One entry per input node, in input order.
    pub nodes: Vec<PlacedNode>,
    /// One entry per input edge, in input order.
    pub edges: Vec<RoutedEdge>,
    /// Edge crossings between adjacent layers in the chosen ordering.
    pub crossings: usize,
    /// Canvas width.
    pub width: f64,
    /// Canvas height.
    pub height: f64,
}

/// Vertices of the layered graph: real nodes first, then dummy points of long edges.
struct Layering {
    rank: Vec<usize>,
    width: Vec<f64>,
    /// For each input edge, the vertex chain from source to target.
    chains: Vec<Vec<usize>>,
    /// Edges between adjacent layers (upper, lower).
    segments: Vec<(usize, usize)>,
    /// Per vertex, the vertices one layer up (`preds`) and down (`succs`) it is joined to.
    preds: Vec<Vec<usize>>,
    succs: Vec<Vec<usize>>,
    layers: Vec<Vec<usize>>,
}

impl Layering {
    /// Connected real nodes keep their index; every edge gets a dummy vertex per layer it
    /// passes through. `ends` are the (source, target) node indices of the edges.
    fn new(node_rank: &[usize], node_w: &[f64], ends: &[(usize, usize)]) -> Layering {
        let mut lay = Layering {
            rank: node_rank.to_vec(),
            width: node_w.to_vec(),
            chains: Vec::new(),
            segments: Vec::new(),
            preds: Vec::new(),
            succs: Vec::new(),
            layers: Vec::new(),
        };
        for &(a, b) in ends {
            let mut chain = vec![a];
            for r in node_rank[a] + 1..node_rank[b] {
                lay.rank.push(r);
                lay.width.push(DUMMY_W);
                chain.push(lay.rank.len() - 1);
            }
            chain.push(b);
            for w in chain.windows(2) {
                lay.segments.push((w[0], w[1]));
            }
            lay.chains.push(chain);
        }
        lay.preds = vec![Vec::new(); lay.rank.len()];
        lay.succs = vec![Vec::new(); lay.rank.len()];
        for &(a, b) in &lay.segments {
            lay.succs[a].push(b);
            lay.preds[b].push(a);
        }
        lay
    }

    /// The first ordering of each layer: `real` nodes (connected, sorted as they should
    /// start), then the dummies, into `max_rank + 1` layers.
    fn assign_layers(&mut self, max_rank: usize, real: &[usize], n: usize) {
        self.layers = vec![Vec::new(); max_rank + 1];
        for &v in real {
            self.layers[self.rank[v]].push(v);
        }
        for v in n..self.rank.len() {
            self.layers[self.rank[v]].push(v);
        }
    }

    /// Crossing reduction: alternate down and up barycentre sweeps, keep the best ordering
    /// seen. Returns its number of crossings.
    fn reduce_crossings(&mut self) -> usize {
        let mut best = self.layers.clone();
        let mut best_cross = crossings(&self.layers, &self.segments, &self.rank);
        let mut pos = vec![0f64; self.rank.len()];
        for _ in 0..16 {
            if best_cross == 0 {
                break;
            }
            for down in [true, false] {
                self.sweep(down, &mut pos);
                let c = crossings(&self.layers, &self.segments, &self.rank);
                if c < best_cross {
                    best_cross = c;
                    best = self.layers.clone();
                }
            }
        }
        self.layers = best;
        best_cross
    }

    /// One barycentre sweep, down (each layer ordered by its predecessors) or up (by its
    /// successors); `pos` is scratch space for positions within layers.
    fn sweep(&mut self, down: bool, pos: &mut [f64]) {
        for layer in &self.layers {
            for (i, &v) in layer.iter().enumerate() {
                pos[v] = i as f64;
            }
        }
        let order: Vec<usize> = if down {
            (1..self.layers.len()).collect()
        } else {
            (0..self.layers.len().saturating_sub(1)).rev().collect()
        };
        let nbrs = if down { &self.preds } else { &self.succs };
        for r in order {
            let mut keyed: Vec<(f64, usize)> = self.layers[r]
                .iter()
                .map(|&v| {
                    let k = if nbrs[v].is_empty() {
                        pos[v]
                    } else {
                        nbrs[v].iter().map(|&u| pos[u]).sum::<f64>() / nbrs[v].len() as f64
                    };
                    (k, v)
                })
                .collect();
            keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
            self.layers[r] = keyed.into_iter().map(|(_, v)| v).collect();
            for (i, &v) in self.layers[r].iter().enumerate() {
                pos[v] = i as f64;
            }
        }
    }

    /// Width of a layer packed at the minimum spacing.
    fn packed_width(&self, layer: &[usize]) -> f64 {
        layer.iter().map(|&v| self.width[v]).sum::<f64>()
            + NODE_SEP * layer.len().saturating_sub(1) as f64
    }

    /// x placement: start packed and centred, then pull towards neighbours (down and up
    /// sweeps, the last rounds towards both), then shift so the leftmost box is at the margin.
    fn place_x(&self) -> Vec<f64> {
        let mut x = vec![0f64; self.rank.len()];
        let widest = self
            .layers
            .iter()
            .map(|l| self.packed_width(l))
            .fold(0.0, f64::max);
        for layer in &self.layers {
            let mut acc = (widest - self.packed_width(layer)) / 2.0;
            for &v in layer {
                x[v] = acc + self.width[v] / 2.0;
                acc += self.width[v] + NODE_SEP;
            }
        }
        for round in 0..12 {
            self.pull_towards_neighbours(&mut x, round % 2 == 0, round >= 8);
        }
        let min_left = self
            .layers
            .iter()
            .flatten()
            .map(|&v| x[v] - self.width[v] / 2.0)
            .fold(f64::INFINITY, f64::min);
        let shift = if min_left.is_finite() {
            MARGIN - min_left
        } else {
            0.0
        };
        for v in x.iter_mut() {
            *v += shift;
        }
        x
    }

    /// One placement round over the layers, top down or bottom up: each vertex is pulled
    /// towards the mean x of its neighbours above (down), below (up) or both.
    fn pull_towards_neighbours(&self, x: &mut [f64], down: bool, both: bool) {
        let order: Vec<usize> = if down {
            (0..self.layers.len()).collect()
        } else {
            (0..self.layers.len()).rev().collect()
        };
        for r in order {
            let layer = &self.layers[r];
            let desired: Vec<f64> = layer
                .iter()
                .map(|&v| {
                    let nb: Vec<usize> = if both {
                        self.preds[v]
                            .iter()
                            .chain(&self.succs[v])
                            .copied()
                            .collect()
                    } else if down {
                        self.preds[v].clone()
                    } else {
                        self.succs[v].clone()
                    };
                    if nb.is_empty() {
                        x[v]
                    } else {
                        nb.iter().map(|&u| x[u]).sum::<f64>() / nb.len() as f64
                    }
                })
                .collect();
            for (v, xv) in layer.iter().zip(place_layer(layer, &self.width, &desired)) {
                x[*v] = xv;
            }
        }
    }
}

/// Where the layers of the drawing sit: the top of the first, and the right edge of the
/// widest (isolated nodes go to its right).
struct Frame {
    top: f64,
    main_right: f64,
}

impl Frame {
    /// Centre y of layer `r`.
    fn y_of(&self, r: usize) -> f64 {
        self.top + r as f64 * (NODE_H + RANK_SEP) + NODE_H / 2.0
    }
}

fn crossings(layers: &[Vec<usize>], segments: &[(usize, usize)], rank: &[usize]) -> usize {
    let mut pos = vec![0usize; rank.len()];
    for layer in layers {
        for (i, &v) in layer.iter().enumerate() {
            pos[v] = i;
        }
    }
    let mut by_layer: Vec<Vec<(usize, usize)>> = vec![Vec::new(); layers.len()];
    for &(a, b) in segments {
        by_layer[rank[a]].push((pos[a], pos[b]));
    }
    let mut count = 0;
    for segs in &by_layer {
        for i in 0..segs.len() {
            for j in i + 1..segs.len() {
                let (a1, b1) = segs[i];
                let (a2, b2) = segs[j];
                if (a1 < a2 && b1 > b2) || (a1 > a2 && b1 < b2) {
                    count += 1;
                }
            }
        }
    }
    count
}

/// Least-squares fit of non-decreasing values to `targets` (pool-adjacent-violators).
fn isotonic(targets: &[f64]) -> Vec<f64> {
    let mut blocks: Vec<(f64, usize)> = Vec::new(); // (sum, count)
    for &t in targets {
        blocks.push((t, 1));
        while blocks.len() > 1 {
            let (s2, c2) = blocks[blocks.len() - 1];
            let (s1, c1) = blocks[blocks.len() - 2];
            if s1 / c1 as f64 > s2 / c2 as f64 {
                blocks.pop();
                let last = blocks.len() - 1;
                blocks[last] = (s1 + s2, c1 + c2);
            } else {
                break;
            }
        }
    }
    let mut out = Vec::with_capacity(targets.len());
    for (s, c) in blocks {
        out.extend(std::iter::repeat_n(s / c as f64, c));
    }
    out
}

/// Positions of a layer's vertices closest to `desired` keeping order and minimum spacing.
fn place_layer(layer: &[usize], width: &[f64], desired: &[f64]) -> Vec<f64> {
    // x_i = y_i + c_i with c the packed offsets; spacing holds iff y is non-decreasing.
    let mut c = Vec::with_capacity(layer.len());
    let mut acc = 0.0;
    for (i, &v) in layer.iter().enumerate() {
        if i > 0 {
            acc += (width[layer[i - 1]] + width[v]) / 2.0 + NODE_SEP;
        }
        c.push(acc);
    }
    let targets: Vec<f64> = desired.iter().zip(&c).map(|(d, c)| d - c).collect();
    isotonic(&targets)
        .into_iter()
        .zip(&c)
        .map(|(y, c)| y + c)
        .collect()
}

/// Spreads the ends of the edges that meet at one node side by side (ordered by where
/// the edge comes from or goes to), so that arrowheads do not pile up on the centre.
fn spread_ports(routes: &mut [Vec<P>], chains: &[Vec<usize>], node_w: &[f64], n: usize) {
    let mut incoming: Vec<Vec<(f64, usize)>> = vec![Vec::new(); n];
    let mut outgoing: Vec<Vec<(f64, usize)>> = vec![Vec::new(); n];
    for (e, (route, chain)) in routes.iter().zip(chains).enumerate() {
        let (a, b) = (chain[0], chain[chain.len() - 1]);
        outgoing[a].push((route[1].0, e));
        incoming[b].push((route[route.len() - 2].0, e));
    }
    for v in 0..n {
        for (ends, last) in [(&mut outgoing[v], false), (&mut incoming[v], true)] {
            if ends.len() < 2 {
                continue;
            }
            ends.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
            let k = ends.len() as f64;
            let step = (0.7 * node_w[v] / (k - 1.0)).min(16.0);
            for (i, &(_, e)) in ends.iter().enumerate() {
                let off = (i as f64 - (k - 1.0) / 2.0) * step;
                let idx = if last { routes[e].len() - 1 } else { 0 };
                routes[e][idx].0 += off;
            }
        }
    }
}

impl GraphDrawing {
    /// Longest-path ranks from the roots, or the nodes left on a cycle.
    fn ranks(
        &self,
        index: &std::collections::BTreeMap<&str, usize>,
    ) -> Result<Vec<usize>, FigureError> {
        let n = self.nodes.len();
        let mut indeg = vec![0usize; n];
        let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n];
        for e in &self.edges {
            let (a, b) = (index[e.from.as_str()], index[e.to.as_str()]);
            if a == b {
                return Err(FigureError::InvalidGraph {
                    title: self.title.clone(),
                    reason: format!(
                        "edge {} -> {} is a self-loop; a layered DAG drawing cannot show it (use render_transition_svg)",
                        e.from, e.to
                    ),
                });
            }
            succ[a].push(b);
            indeg[b] += 1;
        }
        let mut rank = vec![0usize; n];
        let mut ready: std::collections::BTreeSet<usize> =
            (0..n).filter(|&v| indeg[v] == 0).collect();
        let mut done = 0;
        while let Some(v) = ready.pop_first() {
            done += 1;
            for &w in &succ[v] {
                rank[w] = rank[w].max(rank[v] + 1);
                indeg[w] -= 1;
                if indeg[w] == 0 {
                    ready.insert(w);
                }
            }
        }
        if done < n {
            let on_cycle: Vec<&str> = (0..n)
                .filter(|&v| indeg[v] > 0)
                .map(|v| self.nodes[v].id.as_str())
                .collect();
            return Err(FigureError::InvalidGraph {
                title: self.title.clone(),
                reason: format!(
                    "the edges form a cycle through {}; a layered drawing needs a DAG",
                    on_cycle.join(", ")
                ),
            });
        }
        Ok(rank)
    }

    /// Computes the layered layout used by [`GraphDrawing::render_dag_svg`].
    pub fn layered_layout(&self) -> Result<LayeredLayout, FigureError> {
        ensure_fonts()?;
        let index = self.index()?;
        let node_rank = self.ranks(&index)?;
        let n = self.nodes.len();
        let ends: Vec<(usize, usize)> = self
            .edges
            .iter()
            .map(|e| (index[e.from.as_str()], index[e.to.as_str()]))
            .collect();
        let mut has_edge = vec![false; n];
        for &(a, b) in &ends {
            has_edge[a] = true;
            has_edge[b] = true;
        }
        let mut node_w = Vec::with_capacity(n);
        for node in &self.nodes {
            node_w.push((text_size(&node.label, NODE_FONT)?.0 + 2.0 * PAD_X).max(64.0));
        }
        let mut lay = Layering::new(&node_rank, &node_w, &ends);
        let max_rank = (0..n).filter(|&v| has_edge[v]).map(|v| node_rank[v]).max();
        if let Some(max_rank) = max_rank {
            let groups = self.groups();
            let group_of = |v: usize| {
                groups
                    .iter()
                    .position(|g| *g == self.nodes[v].group)
                    .unwrap_or(0)
            };
            let mut real: Vec<usize> = (0..n).filter(|&v| has_edge[v]).collect();
            real.sort_by_key(|&v| (group_of(v), v));
            lay.assign_layers(max_rank, &real, n);
        }
        let crossings = lay.reduce_crossings();
        let x = lay.place_x();
        let frame = Frame {
            top: MARGIN + if self.title.is_empty() { 0.0 } else { TITLE_H },
            main_right: lay
                .layers
                .iter()
                .flatten()
                .map(|&v| x[v] + lay.width[v] / 2.0)
                .fold(MARGIN, f64::max),
        };
        let nodes = self.placed_nodes(&lay, &x, &has_edge, &frame, max_rank.is_some());
        let mut routes: Vec<Vec<P>> = lay
            .chains
            .iter()
            .map(|chain| {
                chain
                    .iter()
                    .map(|&v| (x[v], frame.y_of(lay.rank[v])))
                    .collect()
            })
            .collect();
        spread_ports(&mut routes, &lay.chains, &node_w, n);
        let edges = self
            .edges
            .iter()
            .zip(routes)
            .map(|(e, points)| RoutedEdge {
                from: e.from.clone(),
                to: e.to.clone(),
                points,
            })
            .collect();
        let (width, height) = self.canvas_size(&nodes, &frame)?;
        Ok(LayeredLayout {
            nodes,
            edges,
            crossings,
            width: width.ceil(),
            height: height.ceil(),
        })
    }

    /// Every input node placed: connected ones at their layer and x, isolated ones in a
    /// column to the right of the drawing (`has_layers`: whether there is a drawing).
    fn placed_nodes(
        &self,
        lay: &Layering,
        x: &[f64],
        has_edge: &[bool],
        frame: &Frame,
        has_layers: bool,
    ) -> Vec<PlacedNode> {
        let n = self.nodes.len();
        let isolated: Vec<usize> = (0..n).filter(|&v| !has_edge[v]).collect();
        let iso_w = isolated.iter().map(|&v| lay.width[v]).fold(0.0, f64::max);
        let iso_cx = if has_layers {
            frame.main_right + ISOLATED_GAP + 12.0 + iso_w / 2.0
        } else {
            MARGIN + 12.0 + iso_w / 2.0
        };
        let mut nodes = Vec::with_capacity(n);
        for v in 0..n {
            let (xv, yv, rank, order, iso) = if has_edge[v] {
                let r = lay.rank[v];
                let order = lay.layers[r].iter().position(|&u| u == v).unwrap_or(0);
                (x[v], frame.y_of(r), r, order, false)
            } else {
                let k = isolated.iter().position(|&u| u == v).unwrap_or(0);
                (iso_cx, frame.y_of(k) + 14.0, 0, k, true)
            };
            nodes.push(PlacedNode {
                id: self.nodes[v].id.clone(),
                rank,
                order,
                x: xv,
                y: yv,
                width: lay.width[v],
                height: NODE_H,
                isolated: iso,
            });
        }
        nodes
    }

    /// Canvas width and height (before rounding up) around the placed nodes, the title and
    /// the legend.
    fn canvas_size(&self, nodes: &[PlacedNode], frame: &Frame) -> Result<(f64, f64), FigureError> {
        let right = nodes
            .iter()
            .map(|p| p.x + p.width / 2.0 + if p.isolated { 12.0 } else { 0.0 })
            .fold(frame.main_right, f64::max);
        let bottom = nodes
            .iter()
            .map(|p| p.y + p.height / 2.0 + if p.isolated { 12.0 } else { 0.0 })
            .fold(frame.top, f64::max);
        let legend_w = legend_width(&self.legend_groups())?;
        let width = (right + MARGIN)
            .max(legend_w + 2.0 * MARGIN)
            .max(text_size(&self.title, 19.0)?.0 + 2.0 * MARGIN);
        let legend_h = if self.groups().len() > 1 {
            LEGEND_H
        } else {
            0.0
        };
        let height = bottom + 16.0 + legend_h + MARGIN;
        Ok((width, height))
    }

    fn legend_groups(&self) -> Vec<(String, Rgb)> {
        let groups = self.groups();
        if groups.len() < 2 {
            return Vec::new();
        }
        groups
            .iter()
            .map(|g| (g.to_string(), self.group_color(g)))
            .collect()
    }

    /// SVG of the layered drawing at its natural size (computed from the layout).
    pub fn render_dag_svg(&self) -> Result<String, FigureError> {
        svg_of(&self.dag_painter()?)
    }

    /// PNG of the layered drawing, scaled uniformly to fit `width`×`height` and centred.
    pub fn render_dag_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(&self.dag_painter()?, width, height)
    }

    fn dag_painter(&self) -> Result<Fitted<DagPainter<'_>>, FigureError> {
        Ok(Fitted(DagPainter {
            graph: self,
            layout: self.layered_layout()?,
        }))
    }
}

struct DagPainter<'a> {
    graph: &'a GraphDrawing,
    layout: LayeredLayout,
}

impl Laid for DagPainter<'_> {
    fn figure_name(&self) -> String {
        format!("graph drawing \"{}\"", self.graph.title)
    }

    fn extent(&self) -> (f64, f64) {
        (self.layout.width, self.layout.height)
    }

    fn draw<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), FigureError> {
        let lay = &self.layout;
        if !self.graph.title.is_empty() {
            pen.text(
                &self.graph.title,
                (lay.width / 2.0, MARGIN),
                19.0,
                Rgb(0, 0, 0),
                HPos::Center,
                VPos::Top,
            )?;
        }
        let labels = self.draw_edges(pen)?;
        self.draw_edge_labels(pen, labels)?;
        self.draw_isolated_box(pen)?;
        for (node, placed) in self.graph.nodes.iter().zip(&lay.nodes) {
            let color = self.graph.group_color(&node.group);
            let outline = rounded_rect((placed.x, placed.y), placed.width, placed.height, 9.0);
            pen.fill(&outline, color.lighten(0.72))?;
            pen.closed(&outline, color, 1.8)?;
            pen.text(
                &node.label,
                (placed.x, placed.y),
                NODE_FONT,
                Rgb(20, 20, 20),
                HPos::Center,
                VPos::Center,
            )?;
        }
        let groups = self.graph.legend_groups();
        if !groups.is_empty() {
            let w = legend_width(&groups)?;
            legend(
                pen,
                &groups,
                ((lay.width - w) / 2.0, lay.height - MARGIN - LEGEND_H / 2.0),
            )?;
        }
        Ok(())
    }
}

/// The corners (low, high) of a box around centre `c` of size `w` × `h`.
fn corners(c: P, w: f64, h: f64) -> (P, P) {
    (
        (c.0 - w / 2.0, c.1 - h / 2.0),
        (c.0 + w / 2.0, c.1 + h / 2.0),
    )
}

impl DagPainter<'_> {
    /// Every edge as a smoothed arrow from box to box; returns the labels to place with
    /// the path of their edge.
    fn draw_edges<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
    ) -> Result<Vec<(String, Vec<P>)>, FigureError> {
        let lay = &self.layout;
        let max_w = max_weight(&self.graph.edges);
        let edge_color = Rgb(70, 70, 70);
        let find = |id: &str| lay.nodes.iter().position(|p| p.id == id).unwrap_or(0);
        let inside = |i: usize| {
            let p = &lay.nodes[i];
            let ((cx, cy), w, h) = ((p.x, p.y), p.width, p.height);
            move |q: P| (q.0 - cx).abs() <= w / 2.0 + 2.0 && (q.1 - cy).abs() <= h / 2.0 + 2.0
        };
        let mut labels = Vec::new();
        for (e, routed) in self.graph.edges.iter().zip(&lay.edges) {
            let curve = smooth_through(&routed.points, 12);
            let path = trim(&curve, inside(find(&e.from)), inside(find(&e.to)));
            let w = edge_width(e.weight, max_w);
            pen.arrow(&path, edge_color, w)?;
            if let Some(l) = &e.label {
                labels.push((l.clone(), path));
            }
        }
        Ok(labels)
    }

    /// Labels after all edges so that no line crosses over a label's background; each
    /// slides along its edge to the first spot that overlaps no node and no other label.
    fn draw_edge_labels<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        labels: Vec<(String, Vec<P>)>,
    ) -> Result<(), FigureError> {
        let mut taken: Vec<(P, P)> = self
            .layout
            .nodes
            .iter()
            .map(|p| corners((p.x, p.y), p.width, p.height))
            .collect();
        for (text, path) in labels {
            let (w, h) = text_size(&text, 12.0)?;
            let (w, h) = (w + 8.0, h + 4.0);
            let overlaps = |c: P, taken: &[(P, P)]| {
                taken.iter().any(|(lo, hi)| {
                    c.0 - w / 2.0 < hi.0
                        && c.0 + w / 2.0 > lo.0
                        && c.1 - h / 2.0 < hi.1
                        && c.1 + h / 2.0 > lo.1
                })
            };
            let candidates = [0.5, 0.38, 0.62, 0.28, 0.72, 0.2, 0.8];
            let at = candidates
                .iter()
                .map(|&f| along(&path, f))
                .find(|&c| !overlaps(c, &taken))
                .unwrap_or_else(|| midpoint(&path).0);
            taken.push(corners(at, w, h));
            pen.boxed_label(&text, at, 12.0)?;
        }
        Ok(())
    }

    /// A dashed box, titled "isolated", around the nodes without edges (if any).
    fn draw_isolated_box<DB: DrawingBackend>(&self, pen: &Pen<'_, DB>) -> Result<(), FigureError> {
        let isolated: Vec<&PlacedNode> = self.layout.nodes.iter().filter(|p| p.isolated).collect();
        if isolated.is_empty() {
            return Ok(());
        }
        let (mut l, mut t) = (f64::INFINITY, f64::INFINITY);
        let (mut r, mut b) = (0.0, 0.0);
        for p in &isolated {
            let (lo, hi) = corners((p.x, p.y), p.width, p.height);
            (l, t) = (l.min(lo.0), t.min(lo.1));
            (r, b) = (f64::max(r, hi.0), f64::max(b, hi.1));
        }
        let (l, r, t, b) = (l - 10.0, r + 10.0, t - 10.0, b + 10.0);
        pen.dashed(&[(l, t), (r, t), (r, b), (l, b)], ANNOTATION_GREY, 1.0, 5.0)?;
        pen.text(
            "isolated",
            ((l + r) / 2.0, t - 3.0),
            12.0,
            ANNOTATION_GREY,
            HPos::Center,
            VPos::Bottom,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotonic_pools_violators() {
        assert_eq!(isotonic(&[1.0, 3.0, 2.0, 4.0]), vec![1.0, 2.5, 2.5, 4.0]);
        assert_eq!(isotonic(&[3.0, 2.0, 1.0]), vec![2.0, 2.0, 2.0]);
    }

    #[test]
    fn place_layer_keeps_spacing() {
        let width = vec![40.0, 40.0, 40.0];
        let xs = place_layer(&[0, 1, 2], &width, &[0.0, 0.0, 0.0]);
        for w in xs.windows(2) {
            assert!(w[1] - w[0] >= 40.0 + NODE_SEP - 1e-9, "{xs:?}");
        }
        // Centred on the common target.
        assert!((xs.iter().sum::<f64>() / 3.0).abs() < 1e-9);
    }

    #[test]
    fn crossing_count_matches_hand_count() {
        // a->d, b->c with order [a, b] / [c, d]: one crossing.
        let layers = vec![vec![0, 1], vec![2, 3]];
        let rank = vec![0, 0, 1, 1];
        assert_eq!(crossings(&layers, &[(0, 3), (1, 2)], &rank), 1);
        assert_eq!(crossings(&layers, &[(0, 2), (1, 3)], &rank), 0);
    }
}

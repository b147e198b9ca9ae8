//! Layered drawing of a DAG (a Bayesian network in the manner of the paper's Fig. 4):
//! rank = longest path from the roots, long edges routed through dummy points, crossings
//! reduced by barycentre sweeps (the best ordering seen is kept), x positions by repeated
//! least-squares placement towards neighbours under ordering and spacing constraints
//! (isotonic regression), isolated nodes shown apart in a dashed box. Deterministic: all
//! ties are broken by input order.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use serde::{Deserialize, Serialize};

use super::{
    GraphDrawing, P, Pen, along, edge_width, legend_row, legend_width, max_weight, midpoint,
    rounded_rect, smooth_through, text_size, trim,
};
use crate::FigureError;
use crate::chart::{Paint, png_of, svg_of};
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
    layers: Vec<Vec<usize>>,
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
        let mut has_edge = vec![false; n];
        for e in &self.edges {
            has_edge[index[e.from.as_str()]] = true;
            has_edge[index[e.to.as_str()]] = true;
        }
        let mut node_w = Vec::with_capacity(n);
        for node in &self.nodes {
            node_w.push((text_size(&node.label, NODE_FONT)?.0 + 2.0 * PAD_X).max(64.0));
        }

        // Vertices: connected real nodes keep their index; dummies are appended.
        let mut lay = Layering {
            rank: node_rank.clone(),
            width: node_w.clone(),
            chains: Vec::new(),
            segments: Vec::new(),
            layers: Vec::new(),
        };
        for e in &self.edges {
            let (a, b) = (index[e.from.as_str()], index[e.to.as_str()]);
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
        let max_rank = (0..n).filter(|&v| has_edge[v]).map(|v| node_rank[v]).max();
        let groups = self.groups();
        let group_of = |v: usize| {
            groups
                .iter()
                .position(|g| *g == self.nodes[v].group)
                .unwrap_or(0)
        };
        if let Some(max_rank) = max_rank {
            lay.layers = vec![Vec::new(); max_rank + 1];
            let mut real: Vec<usize> = (0..n).filter(|&v| has_edge[v]).collect();
            real.sort_by_key(|&v| (group_of(v), v));
            for v in real {
                lay.layers[node_rank[v]].push(v);
            }
            for v in n..lay.rank.len() {
                lay.layers[lay.rank[v]].push(v);
            }
        }
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); lay.rank.len()];
        let mut succs: Vec<Vec<usize>> = vec![Vec::new(); lay.rank.len()];
        for &(a, b) in &lay.segments {
            succs[a].push(b);
            preds[b].push(a);
        }

        // Crossing reduction: alternate down and up barycentre sweeps, keep the best.
        let mut best = lay.layers.clone();
        let mut best_cross = crossings(&lay.layers, &lay.segments, &lay.rank);
        let mut pos = vec![0f64; lay.rank.len()];
        let set_pos = |layers: &[Vec<usize>], pos: &mut Vec<f64>| {
            for layer in layers {
                for (i, &v) in layer.iter().enumerate() {
                    pos[v] = i as f64;
                }
            }
        };
        for _ in 0..16 {
            if best_cross == 0 {
                break;
            }
            for down in [true, false] {
                set_pos(&lay.layers, &mut pos);
                let order: Vec<usize> = if down {
                    (1..lay.layers.len()).collect()
                } else {
                    (0..lay.layers.len().saturating_sub(1)).rev().collect()
                };
                for r in order {
                    let nbrs = if down { &preds } else { &succs };
                    let mut keyed: Vec<(f64, usize)> = lay.layers[r]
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
                    lay.layers[r] = keyed.into_iter().map(|(_, v)| v).collect();
                    for (i, &v) in lay.layers[r].iter().enumerate() {
                        pos[v] = i as f64;
                    }
                }
                let c = crossings(&lay.layers, &lay.segments, &lay.rank);
                if c < best_cross {
                    best_cross = c;
                    best = lay.layers.clone();
                }
            }
        }
        lay.layers = best;

        // x placement: start packed and centred, then pull towards neighbours.
        let mut x = vec![0f64; lay.rank.len()];
        let widest = lay
            .layers
            .iter()
            .map(|l| {
                l.iter().map(|&v| lay.width[v]).sum::<f64>()
                    + NODE_SEP * l.len().saturating_sub(1) as f64
            })
            .fold(0.0, f64::max);
        for layer in &lay.layers {
            let total: f64 = layer.iter().map(|&v| lay.width[v]).sum::<f64>()
                + NODE_SEP * layer.len().saturating_sub(1) as f64;
            let mut acc = (widest - total) / 2.0;
            for &v in layer {
                x[v] = acc + lay.width[v] / 2.0;
                acc += lay.width[v] + NODE_SEP;
            }
        }
        for round in 0..12 {
            let both = round >= 8;
            let down = round % 2 == 0;
            let order: Vec<usize> = if down {
                (0..lay.layers.len()).collect()
            } else {
                (0..lay.layers.len()).rev().collect()
            };
            for r in order {
                let layer = lay.layers[r].clone();
                let desired: Vec<f64> = layer
                    .iter()
                    .map(|&v| {
                        let nb: Vec<usize> = if both {
                            preds[v].iter().chain(&succs[v]).copied().collect()
                        } else if down {
                            preds[v].clone()
                        } else {
                            succs[v].clone()
                        };
                        if nb.is_empty() {
                            x[v]
                        } else {
                            nb.iter().map(|&u| x[u]).sum::<f64>() / nb.len() as f64
                        }
                    })
                    .collect();
                for (v, xv) in layer.iter().zip(place_layer(&layer, &lay.width, &desired)) {
                    x[*v] = xv;
                }
            }
        }
        let min_left = lay
            .layers
            .iter()
            .flatten()
            .map(|&v| x[v] - lay.width[v] / 2.0)
            .fold(f64::INFINITY, f64::min);
        let shift = if min_left.is_finite() {
            MARGIN - min_left
        } else {
            0.0
        };
        for v in x.iter_mut() {
            *v += shift;
        }
        let top = MARGIN + if self.title.is_empty() { 0.0 } else { TITLE_H };
        let y_of = |r: usize| top + r as f64 * (NODE_H + RANK_SEP) + NODE_H / 2.0;
        let main_right = lay
            .layers
            .iter()
            .flatten()
            .map(|&v| x[v] + lay.width[v] / 2.0)
            .fold(MARGIN, f64::max);

        // Isolated nodes: a column to the right of the drawing.
        let isolated: Vec<usize> = (0..n).filter(|&v| !has_edge[v]).collect();
        let iso_w = isolated.iter().map(|&v| node_w[v]).fold(0.0, f64::max);
        let iso_cx = if max_rank.is_some() {
            main_right + ISOLATED_GAP + 12.0 + iso_w / 2.0
        } else {
            MARGIN + 12.0 + iso_w / 2.0
        };
        let mut nodes = Vec::with_capacity(n);
        for v in 0..n {
            let (xv, yv, rank, order, iso) = if has_edge[v] {
                let r = node_rank[v];
                let order = lay.layers[r].iter().position(|&u| u == v).unwrap_or(0);
                (x[v], y_of(r), r, order, false)
            } else {
                let k = isolated.iter().position(|&u| u == v).unwrap_or(0);
                (iso_cx, y_of(k) + 14.0, 0, k, true)
            };
            nodes.push(PlacedNode {
                id: self.nodes[v].id.clone(),
                rank,
                order,
                x: xv,
                y: yv,
                width: node_w[v],
                height: NODE_H,
                isolated: iso,
            });
        }
        let mut routes: Vec<Vec<P>> = lay
            .chains
            .iter()
            .map(|chain| chain.iter().map(|&v| (x[v], y_of(lay.rank[v]))).collect())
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
        let right = nodes
            .iter()
            .map(|p| p.x + p.width / 2.0 + if p.isolated { 12.0 } else { 0.0 })
            .fold(main_right, f64::max);
        let bottom = nodes
            .iter()
            .map(|p| p.y + p.height / 2.0 + if p.isolated { 12.0 } else { 0.0 })
            .fold(top, f64::max);
        let legend_w = legend_width(&self.legend_groups())?;
        let width = (right + MARGIN)
            .max(legend_w + 2.0 * MARGIN)
            .max(text_size(&self.title, 19.0)?.0 + 2.0 * MARGIN);
        let height = bottom + 16.0 + if groups.len() > 1 { LEGEND_H } else { 0.0 } + MARGIN;
        Ok(LayeredLayout {
            nodes,
            edges,
            crossings: best_cross,
            width: width.ceil(),
            height: height.ceil(),
        })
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
        svg_of(&DagPainter {
            graph: self,
            layout: self.layered_layout()?,
        })
    }

    /// PNG of the layered drawing, scaled uniformly to fit `width`×`height` and centred.
    pub fn render_dag_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(
            &DagPainter {
                graph: self,
                layout: self.layered_layout()?,
            },
            width,
            height,
        )
    }
}

struct DagPainter<'a> {
    graph: &'a GraphDrawing,
    layout: LayeredLayout,
}

/// Uniform scale and centring offset that fit a `natural` canvas into the root area.
pub(crate) fn fit(root_dim: (u32, u32), natural: (f64, f64)) -> (f64, P) {
    let (w, h) = (f64::from(root_dim.0), f64::from(root_dim.1));
    let s = (w / natural.0).min(h / natural.1);
    (s, ((w - natural.0 * s) / 2.0, (h - natural.1 * s) / 2.0))
}

impl Paint for DagPainter<'_> {
    fn figure_name(&self) -> String {
        format!("graph drawing \"{}\"", self.graph.title)
    }

    fn natural_size(&self) -> (u32, u32) {
        (self.layout.width as u32, self.layout.height as u32)
    }

    fn validate(&self) -> Result<(), FigureError> {
        Ok(())
    }

    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _s: f64,
    ) -> Result<(), FigureError> {
        let name = self.figure_name();
        root.fill(&WHITE).map_err(crate::chart::draw_err(&name))?;
        let lay = &self.layout;
        let (scale, offset) = fit(root.dim_in_pixel(), (lay.width, lay.height));
        let pen = Pen {
            area: root,
            scale,
            offset,
            figure: name,
        };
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
        let max_w = max_weight(&self.graph.edges);
        let edge_color = Rgb(70, 70, 70);
        let boxes: Vec<(P, f64, f64)> = lay
            .nodes
            .iter()
            .map(|p| ((p.x, p.y), p.width, p.height))
            .collect();
        let find = |id: &str| lay.nodes.iter().position(|p| p.id == id).unwrap_or(0);
        let inside = |i: usize| {
            let ((cx, cy), w, h) = boxes[i];
            move |p: P| (p.0 - cx).abs() <= w / 2.0 + 2.0 && (p.1 - cy).abs() <= h / 2.0 + 2.0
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
        // Labels after all edges so that no line crosses over a label's background; each
        // slides along its edge to the first spot that overlaps no node and no other label.
        let mut taken: Vec<(P, P)> = lay
            .nodes
            .iter()
            .map(|p| {
                (
                    (p.x - p.width / 2.0, p.y - p.height / 2.0),
                    (p.x + p.width / 2.0, p.y + p.height / 2.0),
                )
            })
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
            taken.push((
                (at.0 - w / 2.0, at.1 - h / 2.0),
                (at.0 + w / 2.0, at.1 + h / 2.0),
            ));
            pen.boxed_label(&text, at, 12.0)?;
        }
        let isolated: Vec<&PlacedNode> = lay.nodes.iter().filter(|p| p.isolated).collect();
        if !isolated.is_empty() {
            let l = isolated
                .iter()
                .map(|p| p.x - p.width / 2.0)
                .fold(f64::INFINITY, f64::min)
                - 10.0;
            let r = isolated
                .iter()
                .map(|p| p.x + p.width / 2.0)
                .fold(0.0, f64::max)
                + 10.0;
            let t = isolated
                .iter()
                .map(|p| p.y - p.height / 2.0)
                .fold(f64::INFINITY, f64::min)
                - 10.0;
            let b = isolated
                .iter()
                .map(|p| p.y + p.height / 2.0)
                .fold(0.0, f64::max)
                + 10.0;
            pen.dashed(&[(l, t), (r, t), (r, b), (l, b)], ANNOTATION_GREY, 1.0, 5.0)?;
            pen.text(
                "isolated",
                ((l + r) / 2.0, t - 3.0),
                12.0,
                ANNOTATION_GREY,
                HPos::Center,
                VPos::Bottom,
            )?;
        }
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
        let legend = self.graph.legend_groups();
        if !legend.is_empty() {
            let w = legend_width(&legend)?;
            legend_row(
                &pen,
                &legend,
                ((lay.width - w) / 2.0, lay.height - MARGIN - LEGEND_H / 2.0),
            )?;
        }
        Ok(())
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

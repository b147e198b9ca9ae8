//! Several state diagrams on one canvas, as the paper's Fig. 6 (one panel per slot and
//! object): one title, the panels on a grid, one legend for all of them.
//!
//! The SVG is written directly with coordinates to 0.01 px (plotters' SVG backend rounds
//! every coordinate to a whole pixel, which makes sampled curves jagged and ellipses lumpy);
//! states are SVG `<ellipse>` elements. The PNG is drawn with plotters like every other
//! figure.

use std::cell::RefCell;
use std::fmt::Write as _;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use super::transition::{LABEL_FONT, LEGEND_H, MARGIN, STATE_FONT, StateLayout, TITLE_FONT};
use super::{
    Fitted, GraphDrawing, Laid, P, Pen, add, edge_width, ellipse, legend_width, max_weight, mul,
    norm, perp, rounded_rect, sub, text_size, unit,
};
use crate::FigureError;
use crate::chart::png_of;
use crate::style::{FONT_FAMILY, Rgb, ensure_fonts, scale_for};

/// Font size of the whole figure's title.
pub const GRID_TITLE_FONT: f64 = 20.0;
const GAP: f64 = 12.0;
const GRID_TITLE_H: f64 = 44.0;
const LEGEND_FONT: f64 = 14.0;

/// What a diagram is drawn with: plotters (PNG) or the float SVG writer.
pub(crate) trait Canvas {
    fn fill(&self, outline: &[P], color: Rgb) -> Result<(), FigureError>;
    fn line(&self, points: &[P], color: Rgb, width: f64) -> Result<(), FigureError>;
    #[allow(clippy::too_many_arguments)]
    fn text(
        &self,
        text: &str,
        at: P,
        size: f64,
        color: Rgb,
        h: HPos,
        v: VPos,
    ) -> Result<(), FigureError>;
    /// A filled, outlined ellipse.
    fn ellipse(
        &self,
        c: P,
        radii: P,
        fill: Rgb,
        stroke: Rgb,
        width: f64,
    ) -> Result<(), FigureError> {
        let outline = ellipse(c, radii.0, radii.1);
        self.fill(&outline, fill)?;
        let mut closed = outline.clone();
        closed.push(outline[0]);
        self.line(&closed, stroke, width)
    }
}

impl<DB: DrawingBackend> Canvas for Pen<'_, DB> {
    fn fill(&self, outline: &[P], color: Rgb) -> Result<(), FigureError> {
        Pen::fill(self, outline, color)
    }
    fn line(&self, points: &[P], color: Rgb, width: f64) -> Result<(), FigureError> {
        Pen::line(self, points, color, width)
    }
    fn text(
        &self,
        text: &str,
        at: P,
        size: f64,
        color: Rgb,
        h: HPos,
        v: VPos,
    ) -> Result<(), FigureError> {
        Pen::text(self, text, at, size, color, h, v)
    }
}

/// A number with at most two decimals, trailing zeros dropped ("12.5", "3", "-0.25").
pub(crate) fn num(v: f64) -> String {
    let mut s = format!("{:.2}", v);
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" { "0".to_string() } else { s }
}

fn hex(c: Rgb) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes SVG elements with fractional coordinates, shifted by `offset`.
pub(crate) struct SvgCanvas<'a> {
    pub out: &'a RefCell<String>,
    pub offset: P,
}

impl SvgCanvas<'_> {
    fn path_data(&self, points: &[P]) -> String {
        let mut d = String::new();
        for (i, p) in points.iter().enumerate() {
            let _ = write!(
                d,
                "{}{} {}",
                if i == 0 { "M" } else { " L" },
                num(p.0 + self.offset.0),
                num(p.1 + self.offset.1)
            );
        }
        d
    }
}

impl Canvas for SvgCanvas<'_> {
    fn fill(&self, outline: &[P], color: Rgb) -> Result<(), FigureError> {
        if outline.is_empty() {
            return Ok(());
        }
        let _ = writeln!(
            self.out.borrow_mut(),
            "<path d=\"{} Z\" fill=\"{}\"/>",
            self.path_data(outline),
            hex(color)
        );
        Ok(())
    }

    fn line(&self, points: &[P], color: Rgb, width: f64) -> Result<(), FigureError> {
        if points.len() < 2 {
            return Ok(());
        }
        let _ = writeln!(
            self.out.borrow_mut(),
            "<path d=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" \
             stroke-linecap=\"round\" stroke-linejoin=\"round\"/>",
            self.path_data(points),
            hex(color),
            num(width)
        );
        Ok(())
    }

    fn text(
        &self,
        text: &str,
        at: P,
        size: f64,
        color: Rgb,
        h: HPos,
        v: VPos,
    ) -> Result<(), FigureError> {
        let anchor = match h {
            HPos::Left => "start",
            HPos::Center => "middle",
            HPos::Right => "end",
        };
        // Vertical placement from the baseline, as plotters' SVG backend does it.
        let dy = match v {
            VPos::Top => " dy=\"0.76em\"",
            VPos::Center => " dy=\"0.35em\"",
            VPos::Bottom => "",
        };
        let _ = writeln!(
            self.out.borrow_mut(),
            "<text x=\"{}\" y=\"{}\"{dy} text-anchor=\"{anchor}\" font-family=\"{FONT_FAMILY}\" \
             font-size=\"{}\" fill=\"{}\">{}</text>",
            num(at.0 + self.offset.0),
            num(at.1 + self.offset.1),
            num(size),
            hex(color),
            xml_escape(text)
        );
        Ok(())
    }

    fn ellipse(
        &self,
        c: P,
        radii: P,
        fill: Rgb,
        stroke: Rgb,
        width: f64,
    ) -> Result<(), FigureError> {
        let _ = writeln!(
            self.out.borrow_mut(),
            "<ellipse cx=\"{}\" cy=\"{}\" rx=\"{}\" ry=\"{}\" fill=\"{}\" stroke=\"{}\" \
             stroke-width=\"{}\"/>",
            num(c.0 + self.offset.0),
            num(c.1 + self.offset.1),
            num(radii.0),
            num(radii.1),
            hex(fill),
            hex(stroke),
            num(width)
        );
        Ok(())
    }
}

/// A polyline ending in a filled arrowhead at its last point.
pub(crate) fn arrow<C: Canvas>(
    c: &C,
    points: &[P],
    color: Rgb,
    width: f64,
) -> Result<(), FigureError> {
    if points.len() < 2 {
        return Ok(());
    }
    let tip = points[points.len() - 1];
    let len = 9.0 + 1.6 * width;
    // Direction from the last sample at least `len` back, so curves point the right way.
    let back = points
        .iter()
        .rev()
        .find(|p| norm(sub(tip, **p)) >= len)
        .copied()
        .unwrap_or(points[0]);
    let d = unit(sub(tip, back));
    let n = perp(d);
    let base = sub(tip, mul(d, len));
    let head = [
        tip,
        add(base, mul(n, len * 0.42)),
        add(base, mul(n, -len * 0.42)),
    ];
    let mut shaft: Vec<P> = points
        .iter()
        .copied()
        .take_while(|p| norm(sub(tip, *p)) > len * 0.7)
        .collect();
    shaft.push(sub(tip, mul(d, len * 0.7)));
    c.line(&shaft, color, width)?;
    c.fill(&head, color)
}

/// Text on a white rounded background (edge labels).
pub(crate) fn boxed_label<C: Canvas>(
    c: &C,
    text: &str,
    at: P,
    size: f64,
) -> Result<(), FigureError> {
    let (w, h) = text_size(text, size)?;
    c.fill(&rounded_rect(at, w + 8.0, h + 4.0, 3.0), Rgb(255, 255, 255))?;
    c.text(text, at, size, Rgb(40, 40, 40), HPos::Center, VPos::Center)
}

/// A legend row (swatch + group name) starting at `at`.
pub(crate) fn legend<C: Canvas>(c: &C, groups: &[(String, Rgb)], at: P) -> Result<(), FigureError> {
    let mut x = at.0;
    for (name, color) in groups {
        let sw = rounded_rect((x + 9.0, at.1), 18.0, 14.0, 3.0);
        c.fill(&sw, color.lighten(0.72))?;
        let mut closed = sw.clone();
        if let Some(&first) = sw.first() {
            closed.push(first);
        }
        c.line(&closed, *color, 1.5)?;
        c.text(
            name,
            (x + 24.0, at.1),
            LEGEND_FONT,
            Rgb(30, 30, 30),
            HPos::Left,
            VPos::Center,
        )?;
        x += 24.0 + text_size(name, LEGEND_FONT)?.0 + 22.0;
    }
    Ok(())
}

/// One state diagram laid out by `lay`: title, arcs, labels, states and (when `with_legend`)
/// its legend row.
pub(crate) fn draw_diagram<C: Canvas>(
    c: &C,
    graph: &GraphDrawing,
    lay: &StateLayout,
    with_legend: bool,
) -> Result<(), FigureError> {
    if !graph.title.is_empty() {
        c.text(
            &graph.title,
            (lay.width / 2.0, MARGIN),
            TITLE_FONT,
            Rgb(0, 0, 0),
            HPos::Center,
            VPos::Top,
        )?;
    }
    let arcs = graph.arcs(&lay.states)?;
    let max_w = max_weight(&graph.edges);
    for (a, e) in arcs.iter().zip(&graph.edges) {
        arrow(c, &a.path, Rgb(60, 60, 60), edge_width(e.weight, max_w))?;
    }
    for (a, e) in arcs.iter().zip(&graph.edges) {
        if let Some(l) = &e.label {
            boxed_label(c, l, a.label_at, LABEL_FONT)?;
        }
    }
    for (node, s) in graph.nodes.iter().zip(&lay.states) {
        let color = graph.group_color(&node.group);
        c.ellipse((s.x, s.y), (s.rx, s.ry), color.lighten(0.72), color, 1.8)?;
        c.text(
            &node.label,
            (s.x, s.y),
            STATE_FONT,
            Rgb(20, 20, 20),
            HPos::Center,
            VPos::Center,
        )?;
    }
    let groups = graph.legend_groups_for_states();
    if with_legend && !groups.is_empty() {
        let w = legend_width(&groups)?;
        legend(
            c,
            &groups,
            ((lay.width - w) / 2.0, lay.height - MARGIN - LEGEND_H / 2.0),
        )?;
    }
    Ok(())
}

/// State diagrams on a grid with one title and one legend (the paper's Fig. 6: a panel per
/// slot and object).
#[derive(Debug, Clone)]
pub struct TransitionPanels {
    /// The whole figure's title.
    pub title: String,
    /// The panels, row by row.
    pub panels: Vec<GraphDrawing>,
    /// Panels per row (at least 1).
    pub columns: usize,
}

/// Where every panel goes.
struct Grid {
    /// Each panel's top-left corner and its own layout (without a legend).
    panels: Vec<(P, StateLayout)>,
    legend: Vec<(String, Rgb)>,
    width: f64,
    height: f64,
}

impl TransitionPanels {
    /// Panels drawn `columns` to a row under `title`.
    pub fn new(title: impl Into<String>, panels: Vec<GraphDrawing>, columns: usize) -> Self {
        TransitionPanels {
            title: title.into(),
            panels,
            columns: columns.max(1),
        }
    }

    fn grid(&self) -> Result<Grid, FigureError> {
        ensure_fonts()?;
        if self.panels.is_empty() {
            return Err(FigureError::InvalidGraph {
                title: self.title.clone(),
                reason: "no panels to draw; add at least one state diagram".to_string(),
            });
        }
        let columns = self.columns.max(1);
        let layouts: Vec<StateLayout> = self
            .panels
            .iter()
            .map(|g| g.state_layout_with(false))
            .collect::<Result<_, _>>()?;
        let rows = layouts.len().div_ceil(columns);
        let col_w: Vec<f64> = (0..columns)
            .map(|c| {
                (0..rows)
                    .filter_map(|r| layouts.get(r * columns + c).map(|l| l.width))
                    .fold(0.0, f64::max)
            })
            .collect();
        let row_h: Vec<f64> = (0..rows)
            .map(|r| {
                (0..columns)
                    .filter_map(|c| layouts.get(r * columns + c).map(|l| l.height))
                    .fold(0.0, f64::max)
            })
            .collect();
        let mut legend: Vec<(String, Rgb)> = Vec::new();
        for g in &self.panels {
            for (name, color) in g.legend_groups_for_states() {
                if !legend.iter().any(|(n, _)| *n == name) {
                    legend.push((name, color));
                }
            }
        }
        let grid_w = col_w.iter().sum::<f64>() + GAP * (columns as f64 - 1.0);
        let title_w = if self.title.is_empty() {
            0.0
        } else {
            text_size(&self.title, GRID_TITLE_FONT)?.0
        };
        let legend_w = if legend.is_empty() {
            0.0
        } else {
            legend_width(&legend)?
        };
        let width = (grid_w.max(title_w).max(legend_w) + 2.0 * GAP).ceil();
        let top = if self.title.is_empty() {
            GAP
        } else {
            GRID_TITLE_H
        };
        let left = (width - grid_w) / 2.0;
        let panels = layouts
            .into_iter()
            .enumerate()
            .map(|(i, l)| {
                let (r, c) = (i / columns, i % columns);
                let x = left + col_w[..c].iter().sum::<f64>() + GAP * c as f64;
                // Centred in its cell.
                let x = x + (col_w[c] - l.width) / 2.0;
                let y = top + row_h[..r].iter().sum::<f64>() + GAP * r as f64;
                ((x, y), l)
            })
            .collect();
        let grid_h = row_h.iter().sum::<f64>() + GAP * (rows as f64 - 1.0);
        let height = (top
            + grid_h
            + if legend.is_empty() {
                0.0
            } else {
                LEGEND_H + GAP
            }
            + GAP)
            .ceil();
        Ok(Grid {
            panels,
            legend,
            width,
            height,
        })
    }

    fn draw_all<C: Canvas>(
        &self,
        whole: &C,
        panel: impl Fn(P) -> C,
        grid: &Grid,
    ) -> Result<(), FigureError> {
        if !self.title.is_empty() {
            whole.text(
                &self.title,
                (grid.width / 2.0, 14.0),
                GRID_TITLE_FONT,
                Rgb(0, 0, 0),
                HPos::Center,
                VPos::Top,
            )?;
        }
        for (g, (origin, lay)) in self.panels.iter().zip(&grid.panels) {
            draw_diagram(&panel(*origin), g, lay, false)?;
        }
        if !grid.legend.is_empty() {
            let w = legend_width(&grid.legend)?;
            legend(
                whole,
                &grid.legend,
                ((grid.width - w) / 2.0, grid.height - GAP - LEGEND_H / 2.0),
            )?;
        }
        Ok(())
    }

    /// SVG at the natural size, coordinates to 0.01 px.
    pub fn render_svg(&self) -> Result<String, FigureError> {
        let grid = self.grid()?;
        let (w, h) = (grid.width, grid.height);
        scale_for(
            &self.figure_name(),
            (w as u32, h as u32),
            w as u32,
            h as u32,
        )?;
        let out = RefCell::new(format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
             viewBox=\"0 0 {w} {h}\">\n<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" \
             fill=\"#ffffff\"/>\n"
        ));
        let whole = SvgCanvas {
            out: &out,
            offset: (0.0, 0.0),
        };
        self.draw_all(
            &whole,
            |origin| SvgCanvas {
                out: &out,
                offset: origin,
            },
            &grid,
        )?;
        let mut s = out.into_inner();
        s.push_str("</svg>\n");
        Ok(s)
    }

    /// PNG of `width`×`height` pixels, scaled uniformly to fit and centred.
    pub fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(
            &Fitted(GridPainter {
                figure: self,
                grid: self.grid()?,
            }),
            width,
            height,
        )
    }

    /// The natural (SVG) size in pixels.
    pub fn natural_size(&self) -> Result<(u32, u32), FigureError> {
        let g = self.grid()?;
        Ok((g.width as u32, g.height as u32))
    }

    fn figure_name(&self) -> String {
        format!("transition panels \"{}\"", self.title)
    }
}

struct GridPainter<'a> {
    figure: &'a TransitionPanels,
    grid: Grid,
}

impl Laid for GridPainter<'_> {
    fn figure_name(&self) -> String {
        self.figure.figure_name()
    }

    fn extent(&self) -> (f64, f64) {
        (self.grid.width, self.grid.height)
    }

    fn draw<DB: DrawingBackend>(&self, whole: &Pen<'_, DB>) -> Result<(), FigureError> {
        self.figure.draw_all(
            whole,
            |origin| Pen {
                area: whole.area,
                scale: whole.scale,
                offset: add(whole.offset, mul(origin, whole.scale)),
                figure: whole.figure.clone(),
            },
            &self.grid,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_two_decimals_without_trailing_zeros() {
        assert_eq!(num(12.0), "12");
        assert_eq!(num(12.5), "12.5");
        assert_eq!(num(1.23456), "1.23");
        assert_eq!(num(-0.001), "0");
        assert_eq!(num(-2.25), "-2.25");
    }
}

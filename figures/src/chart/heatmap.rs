//! Heatmaps for confusion matrices: one cell per (row, column), shaded by value (optionally
//! by the value's share of its row, so that per-class recognition rates stand out), with the
//! value printed in every cell and row/column labels and axis titles around the grid.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};

use super::{Figure, Paint, draw_err, font, png_of, px, svg_of};
use crate::FigureError;
use crate::style::Rgb;

/// How cell values are printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueFormat {
    /// Rounded to an integer (counts).
    Integer,
    /// Fixed number of decimals.
    Fixed(usize),
    /// Multiplied by 100 with the given decimals and a "%" sign (fractions).
    Percent(usize),
}

impl ValueFormat {
    fn format(self, v: f64) -> String {
        match self {
            ValueFormat::Integer => format!("{:.0}", v.round()),
            ValueFormat::Fixed(d) => format!("{v:.d$}"),
            ValueFormat::Percent(d) => format!("{:.d$}%", v * 100.0),
        }
    }
}

/// A labelled matrix drawn as shaded cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Heatmap {
    /// Caption above the grid.
    pub title: String,
    /// Title under the column labels (e.g. "recognised action").
    pub x_label: String,
    /// Title left of the row labels (e.g. "performed action").
    pub y_label: String,
    /// One label per row, top to bottom.
    pub row_labels: Vec<String>,
    /// One label per column, left to right.
    pub col_labels: Vec<String>,
    /// `values[row][col]`.
    pub values: Vec<Vec<f64>>,
    /// How values are printed in the cells.
    pub value_format: ValueFormat,
    /// Shade by each value's share of its row total instead of by the value itself.
    #[serde(default)]
    pub shade_by_row_share: bool,
    /// Natural (SVG) size in pixels.
    pub size: (u32, u32),
}

impl Heatmap {
    /// A confusion matrix of counts: rows are the true classes, columns the predicted ones,
    /// both labelled with `labels`; cells are shaded by their row share.
    pub fn confusion(title: impl Into<String>, labels: &[String], counts: &[Vec<u64>]) -> Self {
        Heatmap {
            title: title.into(),
            x_label: "recognised".to_string(),
            y_label: "true".to_string(),
            row_labels: labels.to_vec(),
            col_labels: labels.to_vec(),
            values: counts
                .iter()
                .map(|r| r.iter().map(|&c| c as f64).collect())
                .collect(),
            value_format: ValueFormat::Integer,
            shade_by_row_share: true,
            size: (560, 480),
        }
    }

    /// Sets the axis titles.
    pub fn axis_titles(mut self, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        self.x_label = x_label.into();
        self.y_label = y_label.into();
        self
    }

    /// SVG at `self.size`.
    pub fn render_svg(&self) -> Result<String, FigureError> {
        svg_of(self)
    }

    /// PNG of `width`×`height` pixels.
    pub fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(self, width, height)
    }

    /// Shade intensity in [0, 1] of every cell.
    fn intensities(&self) -> Vec<Vec<f64>> {
        if self.shade_by_row_share {
            return self
                .values
                .iter()
                .map(|row| {
                    let total: f64 = row.iter().map(|v| v.max(0.0)).sum();
                    row.iter()
                        .map(|v| if total > 0.0 { v.max(0.0) / total } else { 0.0 })
                        .collect()
                })
                .collect();
        }
        let lo = self.values.iter().flatten().fold(0f64, |a, &v| a.min(v));
        let hi = self.values.iter().flatten().fold(0f64, |a, &v| a.max(v));
        let span = if hi > lo { hi - lo } else { 1.0 };
        self.values
            .iter()
            .map(|row| row.iter().map(|v| (v - lo) / span).collect())
            .collect()
    }
}

impl Figure for Heatmap {
    fn render_svg(&self) -> Result<String, FigureError> {
        svg_of(self)
    }
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(self, width, height)
    }
}

/// White to a dark blue, perceptually even enough for a handful of levels.
fn shade(t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    Rgb(lerp(247.0, 8.0), lerp(251.0, 69.0), lerp(255.0, 148.0))
}

impl Paint for Heatmap {
    fn figure_name(&self) -> String {
        format!("heatmap \"{}\"", self.title)
    }

    fn natural_size(&self) -> (u32, u32) {
        self.size
    }

    fn validate(&self) -> Result<(), FigureError> {
        let name = self.figure_name();
        if self.values.is_empty() || self.values[0].is_empty() {
            return Err(FigureError::data(
                &name,
                "values",
                "the matrix is empty; give at least one row and one column",
            ));
        }
        if self.values.len() != self.row_labels.len() {
            return Err(FigureError::data(
                &name,
                "row_labels",
                format!(
                    "{} labels for {} rows; give one label per row",
                    self.row_labels.len(),
                    self.values.len()
                ),
            ));
        }
        for (r, row) in self.values.iter().enumerate() {
            if row.len() != self.col_labels.len() {
                return Err(FigureError::data(
                    &name,
                    format!("values row {r}"),
                    format!(
                        "has {} cells but there are {} column labels; every row needs one cell per column",
                        row.len(),
                        self.col_labels.len()
                    ),
                ));
            }
            if let Some(c) = row.iter().position(|v| !v.is_finite()) {
                return Err(FigureError::data(
                    &name,
                    format!("values[{r}][{c}]"),
                    "is not a finite number",
                ));
            }
        }
        Ok(())
    }

    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: f64,
    ) -> Result<(), FigureError> {
        let name = self.figure_name();
        let err = draw_err(&name);
        root.fill(&WHITE).map_err(&err)?;
        let g = self.geometry(root.dim_in_pixel(), s, &name)?;
        root.draw(&Text::new(
            self.title.clone(),
            (g.width / 2, g.margin),
            font(23.0, s)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(&err)?;
        self.draw_cells(root, &g, s, &name)?;
        // Thin white separators, then a frame around the grid.
        let sep = WHITE.stroke_width(px(1.0, s, 1) as u32);
        for c in 1..g.cols {
            let x = g.left + c * g.cell_w;
            root.draw(&PathElement::new(
                vec![(x, g.top), (x, g.top + g.grid_h())],
                sep,
            ))
            .map_err(&err)?;
        }
        for r in 1..g.rows {
            let y = g.top + r * g.cell_h;
            root.draw(&PathElement::new(
                vec![(g.left, y), (g.left + g.grid_w(), y)],
                sep,
            ))
            .map_err(&err)?;
        }
        root.draw(&Rectangle::new(
            [(g.left, g.top), (g.left + g.grid_w(), g.top + g.grid_h())],
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(&err)?;
        self.draw_labels(root, &g, s, &name)
    }
}

/// Where a heatmap's grid goes on the canvas, in pixels.
struct Geometry {
    width: i32,
    margin: i32,
    left: i32,
    top: i32,
    rows: i32,
    cols: i32,
    cell_w: i32,
    cell_h: i32,
}

impl Geometry {
    fn grid_w(&self) -> i32 {
        self.cell_w * self.cols
    }

    fn grid_h(&self) -> i32 {
        self.cell_h * self.rows
    }
}

impl Heatmap {
    /// The grid's place on a `(w, h)` canvas at scale `s`: right of the widest row label,
    /// below the title, above the column labels and the x axis title.
    fn geometry(&self, (w, h): (u32, u32), s: f64, name: &str) -> Result<Geometry, FigureError> {
        let (w, h) = (w as i32, h as i32);
        let label_font = font(15.0, s);
        let widest_row = self
            .row_labels
            .iter()
            .map(|l| label_font.box_size(l).map(|b| b.0 as i32))
            .collect::<Result<Vec<_>, _>>()
            .map_err(draw_err(name))?
            .into_iter()
            .max()
            .unwrap_or(0);
        let margin = px(12.0, s, 2);
        let top = px(44.0, s, 8);
        let left = margin + px(24.0, s, 4) + widest_row + px(8.0, s, 2);
        let bottom = px(56.0, s, 10);
        let (rows, cols) = (self.values.len() as i32, self.col_labels.len() as i32);
        Ok(Geometry {
            width: w,
            margin,
            left,
            top,
            rows,
            cols,
            cell_w: ((w - left - margin) / cols).max(4),
            cell_h: ((h - top - bottom) / rows).max(4),
        })
    }

    /// Every cell shaded by its intensity, with its value printed in it.
    fn draw_cells<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        g: &Geometry,
        s: f64,
        name: &str,
    ) -> Result<(), FigureError> {
        let err = draw_err(name);
        let shades = self.intensities();
        let value_font = font(17.0, s);
        for (r, row) in self.values.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                let x = g.left + c as i32 * g.cell_w;
                let y = g.top + r as i32 * g.cell_h;
                let t = shades[r][c];
                root.draw(&Rectangle::new(
                    [(x, y), (x + g.cell_w, y + g.cell_h)],
                    shade(t).to_plotters().filled(),
                ))
                .map_err(&err)?;
                let ink = if t > 0.55 { WHITE } else { BLACK };
                root.draw(&Text::new(
                    self.value_format.format(v),
                    (x + g.cell_w / 2, y + g.cell_h / 2),
                    value_font
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                ))
                .map_err(&err)?;
            }
        }
        Ok(())
    }

    /// Row and column labels, then the axis titles.
    fn draw_labels<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        g: &Geometry,
        s: f64,
        name: &str,
    ) -> Result<(), FigureError> {
        let err = draw_err(name);
        let label_font = font(15.0, s);
        let (left, top, grid_w, grid_h) = (g.left, g.top, g.grid_w(), g.grid_h());
        for (r, l) in self.row_labels.iter().enumerate() {
            root.draw(&Text::new(
                l.clone(),
                (
                    left - px(6.0, s, 1),
                    top + r as i32 * g.cell_h + g.cell_h / 2,
                ),
                label_font
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(&err)?;
        }
        for (c, l) in self.col_labels.iter().enumerate() {
            root.draw(&Text::new(
                l.clone(),
                (
                    left + c as i32 * g.cell_w + g.cell_w / 2,
                    top + grid_h + px(6.0, s, 1),
                ),
                label_font
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(&err)?;
        }
        let title_font = font(17.0, s);
        root.draw(&Text::new(
            self.x_label.clone(),
            (left + grid_w / 2, top + grid_h + px(30.0, s, 4)),
            title_font
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(&err)?;
        root.draw(&Text::new(
            self.y_label.clone(),
            (g.margin, top + grid_h / 2),
            title_font
                .transform(FontTransform::Rotate270)
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(&err)?;
        Ok(())
    }
}

//! Grouped bar charts: one cluster of bars per category, one bar per group (e.g. recognition
//! error per action under several viewpoint conditions), optional error bars, printed
//! values and shaded target bands (e.g. the paper's 10–15 % recognition error).

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};

use super::{
    ErrorBarElement, Figure, LegendGlyph, LegendPosition, Marker, Paint, check_range, draw_err,
    draw_legend, font, png_of, px, style_mesh, svg_of,
};
use crate::FigureError;
use crate::style::{ANNOTATION_GREY, Rgb, format_number, palette_color};

/// One group of bars: one value per category.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarGroup {
    /// Legend text.
    pub name: String,
    /// One value per category, in category order.
    pub values: Vec<f64>,
    /// Optional half-widths of error bars, one per category.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub errors: Option<Vec<f64>>,
    /// Colour; `None` takes the palette colour of the group index.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<Rgb>,
}

impl BarGroup {
    /// A group without error bars.
    pub fn new(name: impl Into<String>, values: Vec<f64>) -> Self {
        BarGroup {
            name: name.into(),
            values,
            errors: None,
            color: None,
        }
    }

    /// Adds error bars.
    pub fn with_errors(mut self, errors: Vec<f64>) -> Self {
        self.errors = Some(errors);
        self
    }
}

/// A shaded horizontal band `from..to` across the chart with a label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetBand {
    /// Lower edge.
    pub from: f64,
    /// Upper edge.
    pub to: f64,
    /// Label, shown in the legend beside a swatch of the band.
    pub label: String,
}

/// A grouped bar chart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BarChart {
    /// Caption above the plot.
    pub title: String,
    /// Title under the category labels.
    pub x_label: String,
    /// Y axis title.
    pub y_label: String,
    /// Category names along the x axis.
    pub categories: Vec<String>,
    /// Bar groups; each has one value per category.
    pub groups: Vec<BarGroup>,
    /// Y range; `None` spans 0 (or the lowest value) to 18 % above the highest value, error
    /// bar or band.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_range: Option<(f64, f64)>,
    /// Shaded target bands.
    #[serde(default)]
    pub bands: Vec<TargetBand>,
    /// Decimals of the value printed above each bar; `None` prints nothing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value_decimals: Option<usize>,
    /// Legend placement.
    #[serde(default)]
    pub legend: LegendPosition,
    /// Natural (SVG) size in pixels.
    pub size: (u32, u32),
}

impl BarChart {
    /// An empty 720×480 chart over the given categories.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        categories: Vec<String>,
    ) -> Self {
        BarChart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            categories,
            groups: Vec::new(),
            y_range: None,
            bands: Vec::new(),
            value_decimals: None,
            legend: LegendPosition::default(),
            size: (720, 480),
        }
    }

    /// Adds a group.
    pub fn with_group(mut self, group: BarGroup) -> Self {
        self.groups.push(group);
        self
    }

    /// Adds a target band.
    pub fn with_band(mut self, from: f64, to: f64, label: impl Into<String>) -> Self {
        self.bands.push(TargetBand {
            from,
            to,
            label: label.into(),
        });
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

    fn y_bounds(&self) -> (f64, f64) {
        if let Some(r) = self.y_range {
            return r;
        }
        let mut lo = 0.0f64;
        let mut hi = 0.0f64;
        for g in &self.groups {
            for (i, v) in g.values.iter().enumerate() {
                let e = g.errors.as_ref().map_or(0.0, |e| e[i]);
                lo = lo.min(v - e);
                hi = hi.max(v + e);
            }
        }
        for b in &self.bands {
            lo = lo.min(b.from);
            hi = hi.max(b.to);
        }
        if hi <= lo {
            hi = lo + 1.0;
        }
        let pad = (hi - lo) * 0.18;
        (if lo < 0.0 { lo - pad } else { lo }, hi + pad)
    }
}

impl Figure for BarChart {
    fn render_svg(&self) -> Result<String, FigureError> {
        svg_of(self)
    }
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(self, width, height)
    }
}

impl Paint for BarChart {
    fn figure_name(&self) -> String {
        format!("bar chart \"{}\"", self.title)
    }

    fn natural_size(&self) -> (u32, u32) {
        self.size
    }

    fn validate(&self) -> Result<(), FigureError> {
        let name = self.figure_name();
        if self.categories.is_empty() {
            return Err(FigureError::data(
                &name,
                "categories",
                "no categories; give at least one",
            ));
        }
        if let Some(r) = self.y_range {
            check_range(&name, "y_range", r)?;
        }
        let n = self.categories.len();
        for g in &self.groups {
            let field = format!("group \"{}\"", g.name);
            if g.values.len() != n {
                return Err(FigureError::data(
                    &name,
                    format!("{field} values"),
                    format!(
                        "has {} values but there are {n} categories; give one value per category",
                        g.values.len()
                    ),
                ));
            }
            if let Some(e) = &g.errors
                && e.len() != n
            {
                return Err(FigureError::data(
                    &name,
                    format!("{field} errors"),
                    format!(
                        "has {} error bars but there are {n} categories; give one per category",
                        e.len()
                    ),
                ));
            }
            let all = g.values.iter().chain(g.errors.iter().flatten());
            for (i, v) in all.enumerate() {
                if !v.is_finite() || (i >= n && *v < 0.0) {
                    return Err(FigureError::data(
                        &name,
                        field,
                        format!(
                            "{v} is not allowed; values must be finite and error bars finite and >= 0"
                        ),
                    ));
                }
            }
        }
        for (i, b) in self.bands.iter().enumerate() {
            if !b.from.is_finite() || !b.to.is_finite() || b.from > b.to {
                return Err(FigureError::data(
                    &name,
                    format!("band {i}"),
                    "a band needs finite edges with from <= to",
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
        let (y0, y1) = self.y_bounds();
        let n = self.categories.len();
        root.fill(&WHITE).map_err(&err)?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, font(23.0, s))
            .margin(px(12.0, s, 2))
            .margin_right(px(24.0, s, 2))
            .x_label_area_size(px(52.0, s, 10))
            .y_label_area_size(px(64.0, s, 10))
            .build_cartesian_2d(0f64..n as f64, y0..y1)
            .map_err(&err)?;
        let no_labels = |_: &f64| String::new();
        let tick = |v: &f64| format_number(*v, 4);
        style_mesh(
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(n + 1)
                .x_label_formatter(&no_labels)
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .y_label_formatter(&tick),
            s,
        )
        .draw()
        .map_err(&err)?;
        let pass = Pass {
            name: &name,
            s,
            y: (y0, y1),
            legend_w: px(18.0, s, 5),
        };
        self.draw_bands(&mut chart, &pass)?;
        for (j, g) in self.groups.iter().enumerate() {
            self.draw_group(&mut chart, &pass, j, g)?;
        }
        // Category labels centred under each cluster, in pixels below the x axis.
        for (i, cat) in self.categories.iter().enumerate() {
            let (x, y) = chart.backend_coord(&(i as f64 + 0.5, y0));
            root.draw(&Text::new(
                cat.clone(),
                (x, y + px(7.0, s, 2)),
                font(13.0, s)
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(&err)?;
        }
        if let Some(pos) = self.legend.to_plotters()
            && !(self.groups.is_empty() && self.bands.is_empty())
        {
            draw_legend(&mut chart, pos, pass.legend_w, s).map_err(&err)?;
        }
        Ok(())
    }
}

/// The plot area of a bar chart: categories at x = 0, 1, ... and numeric values.
type Plot<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What every drawing step of a bar chart needs besides the plot: the figure's name for
/// errors, the scale, the drawn value range and the width of a legend glyph.
struct Pass<'n> {
    name: &'n str,
    s: f64,
    y: (f64, f64),
    legend_w: i32,
}

/// Share of a category's width that its cluster of bars takes.
const CLUSTER_WIDTH: f64 = 0.76;

impl BarChart {
    /// The shaded bands behind the bars. Bands are explained in the legend: a label inside
    /// the band would collide with the value labels of the bars that end in it.
    fn draw_bands<DB: DrawingBackend>(
        &self,
        chart: &mut Plot<'_, DB>,
        pass: &Pass,
    ) -> Result<(), FigureError> {
        let (y0, y1) = pass.y;
        let n = self.categories.len();
        let legend_w = pass.legend_w;
        for b in &self.bands {
            let (a, z) = (b.from.clamp(y0, y1), b.to.clamp(y0, y1));
            let swatch = ANNOTATION_GREY.lighten(0.78);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, a), (n as f64, z)],
                    swatch.to_plotters().filled(),
                )))
                .map_err(draw_err(pass.name))?
                .label(b.label.clone())
                .legend(move |at| LegendGlyph {
                    at,
                    color: swatch,
                    swatch: Some(swatch),
                    line: None,
                    marker: Marker::None,
                    radius: 0,
                    width: legend_w,
                });
        }
        Ok(())
    }

    /// Group `j`: its bar in every category (with its legend entry), error bars and value
    /// labels.
    fn draw_group<DB: DrawingBackend>(
        &self,
        chart: &mut Plot<'_, DB>,
        pass: &Pass,
        j: usize,
        g: &BarGroup,
    ) -> Result<(), FigureError> {
        let err = draw_err(pass.name);
        let (s, (y0, y1)) = (pass.s, pass.y);
        let bar_w = CLUSTER_WIDTH / self.groups.len().max(1) as f64;
        let base = 0f64.clamp(y0, y1);
        let color = g.color.unwrap_or(palette_color(j));
        let c = color.to_plotters();
        let left = |i: usize| i as f64 + (1.0 - CLUSTER_WIDTH) / 2.0 + j as f64 * bar_w;
        let anno = chart
            .draw_series(g.values.iter().enumerate().map(|(i, &v)| {
                let x = left(i);
                Rectangle::new(
                    [
                        (x + bar_w * 0.05, base),
                        (x + bar_w * 0.95, v.clamp(y0, y1)),
                    ],
                    c.filled(),
                )
            }))
            .map_err(&err)?;
        let legend_w = pass.legend_w;
        anno.label(g.name.clone()).legend(move |at| LegendGlyph {
            at,
            color,
            swatch: Some(color),
            line: None,
            marker: Marker::None,
            radius: 0,
            width: legend_w,
        });
        let centre = |i: usize| left(i) + bar_w / 2.0;
        if let Some(errors) = &g.errors {
            chart
                .draw_series(
                    g.values
                        .iter()
                        .zip(errors)
                        .enumerate()
                        .map(|(i, (&v, &e))| {
                            ErrorBarElement::new(
                                centre(i),
                                v - e,
                                v + e,
                                px(6.0, s, 2),
                                Rgb(0, 0, 0),
                                px(1.2, s, 1) as u32,
                            )
                        }),
                )
                .map_err(&err)?;
        }
        if let Some(decimals) = self.value_decimals {
            chart
                .draw_series(g.values.iter().enumerate().map(|(i, &v)| {
                    let top = g.errors.as_ref().map_or(v, |e| v + e[i]);
                    EmptyElement::at((centre(i), top.clamp(y0, y1)))
                        + Text::new(
                            format_number(v, decimals),
                            (0, -px(3.0, s, 1)),
                            font(12.5, s)
                                .color(&BLACK)
                                .pos(Pos::new(HPos::Center, VPos::Bottom)),
                        )
                }))
                .map_err(&err)?;
        }
        Ok(())
    }
}

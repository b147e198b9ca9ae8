//! Line charts: several series of points with optional spread (error bars or a shaded ±sd
//! band), markers, a legend, axis titles and ranges, and annotations (reference lines,
//! labelled shaded regions, labelled point sets) such as the paper's Fig. 9 statement
//! "≈ 1 % wrong actions at ≤ 15 % recognition error".

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};

use super::{
    ErrorBarElement, Figure, LegendGlyph, LegendPosition, Marker, MarkerElement, Paint,
    check_range, draw_err, draw_legend, font, padded_bounds, png_of, px, style_mesh, svg_of,
};
use crate::FigureError;
use crate::style::{ANNOTATION_GREY, Rgb, format_number, palette_color};

/// (min, max) of one axis.
type AxisRange = (f64, f64);

/// One data point; `sd` is the spread drawn as error bar or band (ignored when the series'
/// spread style is [`SpreadStyle::None`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// Abscissa.
    pub x: f64,
    /// Ordinate (e.g. the mean over trials).
    pub y: f64,
    /// Half-width of the spread (e.g. one standard deviation), non-negative.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd: Option<f64>,
}

impl Point {
    /// A point without spread.
    pub fn new(x: f64, y: f64) -> Self {
        Point { x, y, sd: None }
    }

    /// A point with spread `sd`.
    pub fn with_sd(x: f64, y: f64, sd: f64) -> Self {
        Point { x, y, sd: Some(sd) }
    }
}

/// How a series' spread is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpreadStyle {
    /// Spread not drawn.
    None,
    /// Vertical error bars y ± sd (the default).
    #[default]
    ErrorBars,
    /// A translucent band between y − sd and y + sd.
    Band,
}

/// How the points of a series are joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LineStyle {
    /// Solid line (the default).
    #[default]
    Solid,
    /// Dashed line.
    Dashed,
    /// Markers only.
    None,
}

/// One named series of a [`LineChart`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points, drawn in the given order.
    pub points: Vec<Point>,
    /// How `Point::sd` is drawn.
    #[serde(default)]
    pub spread: SpreadStyle,
    /// Marker at each point.
    #[serde(default)]
    pub marker: Marker,
    /// Line joining the points.
    #[serde(default)]
    pub line: LineStyle,
    /// Colour; `None` takes the next palette colour by series index.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub color: Option<Rgb>,
}

impl Series {
    /// A solid series with circle markers and error bars for points that carry an sd.
    pub fn new(name: impl Into<String>, points: Vec<Point>) -> Self {
        Series {
            name: name.into(),
            points,
            spread: SpreadStyle::default(),
            marker: Marker::default(),
            line: LineStyle::default(),
            color: None,
        }
    }

    /// A series from (x, y) pairs.
    pub fn from_xy(name: impl Into<String>, xy: &[(f64, f64)]) -> Self {
        Series::new(name, xy.iter().map(|&(x, y)| Point::new(x, y)).collect())
    }

    /// Sets the spread style.
    pub fn spread(mut self, spread: SpreadStyle) -> Self {
        self.spread = spread;
        self
    }

    /// Sets the marker.
    pub fn marker(mut self, marker: Marker) -> Self {
        self.marker = marker;
        self
    }

    /// Sets the line style.
    pub fn line(mut self, line: LineStyle) -> Self {
        self.line = line;
        self
    }

    /// Sets an explicit colour.
    pub fn color(mut self, color: Rgb) -> Self {
        self.color = Some(color);
        self
    }
}

/// Something drawn on a chart besides the data, in grey, with a label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Annotation {
    /// A dashed horizontal line at `y` across the plot, labelled at its right end.
    HorizontalLine {
        /// Height of the line.
        y: f64,
        /// Label text.
        label: String,
    },
    /// A dashed vertical line at `x`, labelled at its top.
    VerticalLine {
        /// Position of the line.
        x: f64,
        /// Label text.
        label: String,
    },
    /// A shaded rectangle `x.0..x.1` × `y.0..y.1`, labelled inside its upper left corner.
    Region {
        /// Horizontal extent (min, max).
        x: (f64, f64),
        /// Vertical extent (min, max).
        y: (f64, f64),
        /// Label text.
        label: String,
    },
    /// A set of marked points (e.g. published values), labelled next to the last one.
    Points {
        /// The points.
        points: Vec<(f64, f64)>,
        /// Label text.
        label: String,
    },
}

/// A chart of several series against a numeric x axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineChart {
    /// Caption above the plot.
    pub title: String,
    /// X axis title.
    pub x_label: String,
    /// Y axis title.
    pub y_label: String,
    /// X axis range; `None` fits the data and annotations with 5 % padding.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_range: Option<(f64, f64)>,
    /// Y axis range; `None` fits the data (including spreads) and annotations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_range: Option<(f64, f64)>,
    /// The data series.
    pub series: Vec<Series>,
    /// Reference lines, regions and point sets.
    #[serde(default)]
    pub annotations: Vec<Annotation>,
    /// Legend placement.
    #[serde(default)]
    pub legend: LegendPosition,
    /// Natural (SVG) size in pixels.
    pub size: (u32, u32),
}

impl LineChart {
    /// An empty 720×480 chart with the given caption and axis titles.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        LineChart {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range: None,
            y_range: None,
            series: Vec::new(),
            annotations: Vec::new(),
            legend: LegendPosition::default(),
            size: (720, 480),
        }
    }

    /// Adds a series.
    pub fn with_series(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Adds an annotation.
    pub fn with_annotation(mut self, annotation: Annotation) -> Self {
        self.annotations.push(annotation);
        self
    }

    /// Fixes the x axis range.
    pub fn x_range(mut self, min: f64, max: f64) -> Self {
        self.x_range = Some((min, max));
        self
    }

    /// Fixes the y axis range.
    pub fn y_range(mut self, min: f64, max: f64) -> Self {
        self.y_range = Some((min, max));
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

    /// `bounds` widened where a marker lies on an edge of the plot (e.g. a mean of 0 on a
    /// y axis starting at 0), by the marker's radius and stroke, so that it is drawn whole.
    fn marker_room(
        &self,
        ((x0, x1), (y0, y1)): (AxisRange, AxisRange),
        (w, h): (u32, u32),
        s: f64,
    ) -> (AxisRange, AxisRange) {
        // The plot area is the canvas less the caption, margins and label areas (as in
        // `paint`); a lower estimate only gives a little more room.
        let plot_w = (f64::from(w) - (12.0 + 24.0 + 64.0) * s).max(1.0);
        let plot_h = (f64::from(h) - (12.0 * 2.0 + 48.0 + 40.0) * s).max(1.0);
        let room = (3.5 + 2.0 + 1.5) * s;
        let (dx, dy) = (room / plot_w * (x1 - x0), room / plot_h * (y1 - y0));
        let marked = self
            .series
            .iter()
            .filter(|s| s.marker != Marker::None)
            .flat_map(|s| s.points.iter());
        let (mut lo_x, mut hi_x, mut lo_y, mut hi_y) = (false, false, false, false);
        for p in marked {
            let near = |a: f64, b: f64, d: f64| (a - b).abs() < d;
            lo_x |= near(p.x, x0, dx) && p.x >= x0;
            hi_x |= near(p.x, x1, dx) && p.x <= x1;
            lo_y |= near(p.y, y0, dy) && p.y >= y0;
            hi_y |= near(p.y, y1, dy) && p.y <= y1;
        }
        (
            (
                if lo_x { x0 - dx } else { x0 },
                if hi_x { x1 + dx } else { x1 },
            ),
            (
                if lo_y { y0 - dy } else { y0 },
                if hi_y { y1 + dy } else { y1 },
            ),
        )
    }

    /// The x and y axis ranges actually drawn.
    fn bounds(&self) -> Result<(AxisRange, AxisRange), FigureError> {
        let name = self.figure_name();
        let mut xs = Vec::new();
        let mut ys = Vec::new();
        for s in &self.series {
            for p in &s.points {
                xs.push(p.x);
                ys.push(p.y);
                if let (Some(sd), false) = (p.sd, s.spread == SpreadStyle::None) {
                    ys.push(p.y - sd);
                    ys.push(p.y + sd);
                }
            }
        }
        for a in &self.annotations {
            match a {
                Annotation::HorizontalLine { y, .. } => ys.push(*y),
                Annotation::VerticalLine { x, .. } => xs.push(*x),
                Annotation::Region { x, y, .. } => {
                    xs.extend([x.0, x.1]);
                    ys.extend([y.0, y.1]);
                }
                Annotation::Points { points, .. } => {
                    for &(x, y) in points {
                        xs.push(x);
                        ys.push(y);
                    }
                }
            }
        }
        let x = match self.x_range {
            Some(r) => r,
            None => padded_bounds(xs.into_iter()).ok_or_else(|| {
                FigureError::data(
                    &name,
                    "x_range",
                    "no data points or annotations to fit; give x_range or add points",
                )
            })?,
        };
        let y = match self.y_range {
            Some(r) => r,
            None => padded_bounds(ys.into_iter()).ok_or_else(|| {
                FigureError::data(
                    &name,
                    "y_range",
                    "no data points or annotations to fit; give y_range or add points",
                )
            })?,
        };
        Ok((x, y))
    }
}

impl Figure for LineChart {
    fn render_svg(&self) -> Result<String, FigureError> {
        svg_of(self)
    }
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(self, width, height)
    }
}

fn finite(name: &str, field: &str, v: f64) -> Result<(), FigureError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(FigureError::data(
            name,
            field,
            format!("{v} is not a finite number"),
        ))
    }
}

impl Paint for LineChart {
    fn figure_name(&self) -> String {
        format!("line chart \"{}\"", self.title)
    }

    fn natural_size(&self) -> (u32, u32) {
        self.size
    }

    fn validate(&self) -> Result<(), FigureError> {
        let name = self.figure_name();
        if let Some(r) = self.x_range {
            check_range(&name, "x_range", r)?;
        }
        if let Some(r) = self.y_range {
            check_range(&name, "y_range", r)?;
        }
        for s in &self.series {
            for (i, p) in s.points.iter().enumerate() {
                let field = format!("series \"{}\" point {i}", s.name);
                finite(&name, &format!("{field} x"), p.x)?;
                finite(&name, &format!("{field} y"), p.y)?;
                if let Some(sd) = p.sd {
                    finite(&name, &format!("{field} sd"), sd)?;
                    if sd < 0.0 {
                        return Err(FigureError::data(
                            &name,
                            format!("{field} sd"),
                            format!("{sd} is negative; a spread must be >= 0"),
                        ));
                    }
                }
            }
        }
        for (i, a) in self.annotations.iter().enumerate() {
            let field = format!("annotation {i}");
            match a {
                Annotation::HorizontalLine { y, .. } => finite(&name, &field, *y)?,
                Annotation::VerticalLine { x, .. } => finite(&name, &field, *x)?,
                Annotation::Region { x, y, .. } => {
                    for v in [x.0, x.1, y.0, y.1] {
                        finite(&name, &field, v)?;
                    }
                    if x.0 > x.1 || y.0 > y.1 {
                        return Err(FigureError::data(
                            &name,
                            field,
                            "region extents must be given as (min, max)",
                        ));
                    }
                }
                Annotation::Points { points, .. } => {
                    for &(x, y) in points {
                        finite(&name, &field, x)?;
                        finite(&name, &field, y)?;
                    }
                }
            }
        }
        self.bounds().map(|_| ())
    }

    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        s: f64,
    ) -> Result<(), FigureError> {
        let name = self.figure_name();
        let err = draw_err(&name);
        let (x, y) = self.marker_room(self.bounds()?, root.dim_in_pixel(), s);
        root.fill(&WHITE).map_err(&err)?;
        let tick = |v: &f64| format_number(*v, 4);
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, font(23.0, s))
            .margin(px(12.0, s, 2))
            .margin_right(px(24.0, s, 2))
            .x_label_area_size(px(48.0, s, 10))
            .y_label_area_size(px(64.0, s, 10))
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .map_err(&err)?;
        style_mesh(
            chart
                .configure_mesh()
                .x_desc(&self.x_label)
                .y_desc(&self.y_label)
                .x_label_formatter(&tick)
                .y_label_formatter(&tick),
            s,
        )
        .draw()
        .map_err(&err)?;
        let pass = Pass {
            name: &name,
            s,
            x,
            y,
            legend_w: px(24.0, s, 6),
        };
        // Regions first so that data is drawn over them.
        for a in &self.annotations {
            if let Annotation::Region { x, y, label } = a {
                self.draw_region(&mut chart, &pass, (*x, *y), label)?;
            }
        }
        for a in &self.annotations {
            draw_mark(&mut chart, &pass, a)?;
        }
        // Drawn last to first, so that the first series (this run's result, by
        // convention) lies on top of the references drawn after it in the legend.
        for (i, series) in self.series.iter().enumerate().rev() {
            draw_data(&mut chart, &pass, i, series)?;
        }
        self.legend_entries(&mut chart, &pass)?;
        if let Some(pos) = self.legend.to_plotters()
            && !self.series.is_empty()
        {
            draw_legend(&mut chart, pos, pass.legend_w, s).map_err(&err)?;
        }
        Ok(())
    }
}

/// The plot area of a line chart: numeric coordinates on both axes.
type Plot<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What every drawing step of a line chart needs besides the plot: the figure's name for
/// errors, the scale, the drawn axis ranges and the width of a legend glyph.
struct Pass<'n> {
    name: &'n str,
    s: f64,
    x: AxisRange,
    y: AxisRange,
    legend_w: i32,
}

impl Pass<'_> {
    fn grey(&self) -> RGBColor {
        ANNOTATION_GREY.to_plotters()
    }

    /// The grey font of annotation labels.
    fn label_font(&self) -> TextStyle<'static> {
        font(14.0, self.s).color(&self.grey())
    }

    /// Marker radius of the data series (drawn and in the legend).
    fn radius(&self) -> i32 {
        px(3.5, self.s, 1)
    }

    /// Line width of the data series (drawn and in the legend).
    fn line_w(&self) -> u32 {
        px(2.0, self.s, 1) as u32
    }
}

/// Text `label` anchored at data point `at`, shifted by `offset` pixels.
fn draw_label<DB: DrawingBackend>(
    chart: &mut Plot<'_, DB>,
    pass: &Pass,
    at: (f64, f64),
    label: &str,
    offset: (i32, i32),
    style: TextStyle<'static>,
) -> Result<(), FigureError> {
    chart
        .draw_series(std::iter::once(
            EmptyElement::at(at) + Text::new(label.to_string(), offset, style),
        ))
        .map_err(draw_err(pass.name))?;
    Ok(())
}

impl LineChart {
    /// A shaded region, named in the legend (or, without one, above the plot's top left
    /// corner): a label beside the region would run through the data that the region is
    /// about.
    fn draw_region<DB: DrawingBackend>(
        &self,
        chart: &mut Plot<'_, DB>,
        pass: &Pass,
        (x, y): (AxisRange, AxisRange),
        label: &str,
    ) -> Result<(), FigureError> {
        let err = draw_err(pass.name);
        let grey = pass.grey();
        let clamp_x = |v: f64| v.clamp(pass.x.0, pass.x.1);
        let clamp_y = |v: f64| v.clamp(pass.y.0, pass.y.1);
        let corners = [(clamp_x(x.0), clamp_y(y.0)), (clamp_x(x.1), clamp_y(y.1))];
        chart
            .draw_series(std::iter::once(Rectangle::new(
                corners,
                grey.mix(0.14).filled(),
            )))
            .map_err(&err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                corners,
                grey.mix(0.6).stroke_width(1),
            )))
            .map_err(&err)?;
        if self.legend == LegendPosition::Hidden {
            let s = pass.s;
            draw_label(
                chart,
                pass,
                (pass.x.0, pass.y.1),
                label,
                (px(4.0, s, 1), -px(3.0, s, 1)),
                pass.label_font().pos(Pos::new(HPos::Left, VPos::Bottom)),
            )?;
        }
        Ok(())
    }

    /// The legend entries: one per series, then one per region (drawing nothing).
    fn legend_entries<DB: DrawingBackend>(
        &self,
        chart: &mut Plot<'_, DB>,
        pass: &Pass,
    ) -> Result<(), FigureError> {
        let err = draw_err(pass.name);
        let (radius, width) = (pass.radius(), pass.legend_w);
        for (i, series) in self.series.iter().enumerate() {
            let color = series.color.unwrap_or(palette_color(i));
            let has_sd = series.points.iter().any(|p| p.sd.is_some());
            let anno = chart
                .draw_series(std::iter::empty::<MarkerElement<(f64, f64)>>())
                .map_err(&err)?;
            let line_w = pass.line_w();
            let glyph_line = match series.line {
                LineStyle::Solid => Some((line_w, false)),
                LineStyle::Dashed => Some((line_w, true)),
                LineStyle::None => None,
            };
            let swatch = (series.spread == SpreadStyle::Band && has_sd).then(|| color.lighten(0.8));
            let marker = series.marker;
            anno.label(series.name.clone())
                .legend(move |at| LegendGlyph {
                    at,
                    color,
                    swatch,
                    line: glyph_line,
                    marker,
                    radius,
                    width,
                });
        }
        for a in &self.annotations {
            if let Annotation::Region { label, .. } = a {
                let anno = chart
                    .draw_series(std::iter::empty::<MarkerElement<(f64, f64)>>())
                    .map_err(&err)?;
                let swatch = Some(ANNOTATION_GREY.lighten(0.78));
                anno.label(label.clone()).legend(move |at| LegendGlyph {
                    at,
                    color: ANNOTATION_GREY,
                    swatch,
                    line: None,
                    marker: Marker::None,
                    radius,
                    width,
                });
            }
        }
        Ok(())
    }
}

/// A reference line or a marked point set (regions are drawn before the data).
fn draw_mark<DB: DrawingBackend>(
    chart: &mut Plot<'_, DB>,
    pass: &Pass,
    annotation: &Annotation,
) -> Result<(), FigureError> {
    let s = pass.s;
    let ((x0, x1), (y0, y1)) = (pass.x, pass.y);
    match annotation {
        Annotation::HorizontalLine { y, label } => draw_reference_line(
            chart,
            pass,
            [(x0, *y), (x1, *y)],
            label,
            (-px(4.0, s, 1), -px(3.0, s, 1)),
            Pos::new(HPos::Right, VPos::Bottom),
        ),
        Annotation::VerticalLine { x, label } => draw_reference_line(
            chart,
            pass,
            [(*x, y0), (*x, y1)],
            label,
            (px(4.0, s, 1), px(4.0, s, 1)),
            Pos::new(HPos::Left, VPos::Top),
        ),
        Annotation::Points { points, label } => {
            chart
                .draw_series(points.iter().map(|&p| MarkerElement {
                    at: p,
                    shape: Marker::Cross,
                    radius: px(5.0, s, 2),
                    color: Rgb(0, 0, 0),
                    stroke: px(2.0, s, 1) as u32,
                }))
                .map_err(draw_err(pass.name))?;
            match points.last() {
                Some(&last) => draw_label(
                    chart,
                    pass,
                    last,
                    label,
                    (px(8.0, s, 1), -px(6.0, s, 1)),
                    font(14.0, s)
                        .color(&BLACK)
                        .pos(Pos::new(HPos::Left, VPos::Bottom)),
                ),
                None => Ok(()),
            }
        }
        Annotation::Region { .. } => Ok(()),
    }
}

/// A dashed grey line from `ends[0]` to `ends[1]`, labelled at its second end.
fn draw_reference_line<DB: DrawingBackend>(
    chart: &mut Plot<'_, DB>,
    pass: &Pass,
    ends: [(f64, f64); 2],
    label: &str,
    offset: (i32, i32),
    anchor: Pos,
) -> Result<(), FigureError> {
    let s = pass.s;
    chart
        .draw_series(DashedLineSeries::new(
            ends,
            px(6.0, s, 2),
            px(4.0, s, 2),
            pass.grey().stroke_width(px(1.0, s, 1) as u32),
        ))
        .map_err(draw_err(pass.name))?;
    draw_label(
        chart,
        pass,
        ends[1],
        label,
        offset,
        pass.label_font().pos(anchor),
    )
}

/// One data series: its spread (band or error bars), its line and its markers.
fn draw_data<DB: DrawingBackend>(
    chart: &mut Plot<'_, DB>,
    pass: &Pass,
    i: usize,
    series: &Series,
) -> Result<(), FigureError> {
    let err = draw_err(pass.name);
    let s = pass.s;
    let color = series.color.unwrap_or(palette_color(i));
    let c = color.to_plotters();
    draw_spread(chart, pass, series, color)?;
    let xy: Vec<(f64, f64)> = series.points.iter().map(|p| (p.x, p.y)).collect();
    let line_w = pass.line_w();
    match series.line {
        LineStyle::Solid => {
            chart
                .draw_series(LineSeries::new(xy.clone(), c.stroke_width(line_w)))
                .map_err(&err)?;
        }
        LineStyle::Dashed => {
            chart
                .draw_series(DashedLineSeries::new(
                    xy.clone(),
                    px(8.0, s, 2),
                    px(5.0, s, 2),
                    c.stroke_width(line_w),
                ))
                .map_err(&err)?;
        }
        LineStyle::None => {}
    }
    let ((x0, x1), (y0, y1)) = (pass.x, pass.y);
    let inside = |&&(x, y): &&(f64, f64)| x >= x0 && x <= x1 && y >= y0 && y <= y1;
    chart
        .draw_series(xy.iter().filter(inside).map(|&p| MarkerElement {
            at: p,
            shape: series.marker,
            radius: pass.radius(),
            color,
            stroke: px(2.0, s, 1) as u32,
        }))
        .map_err(&err)?;
    Ok(())
}

/// A series' spread: a translucent band or error bars, as its style says.
fn draw_spread<DB: DrawingBackend>(
    chart: &mut Plot<'_, DB>,
    pass: &Pass,
    series: &Series,
    color: Rgb,
) -> Result<(), FigureError> {
    let err = draw_err(pass.name);
    let has_sd = series.points.iter().any(|p| p.sd.is_some());
    if series.spread == SpreadStyle::Band && has_sd {
        let upper = series
            .points
            .iter()
            .map(|p| (p.x, p.y + p.sd.unwrap_or(0.0)));
        let lower = series
            .points
            .iter()
            .rev()
            .map(|p| (p.x, p.y - p.sd.unwrap_or(0.0)));
        let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                color.to_plotters().mix(0.2).filled(),
            )))
            .map_err(&err)?;
    }
    if series.spread == SpreadStyle::ErrorBars {
        let s = pass.s;
        chart
            .draw_series(series.points.iter().filter_map(|p| {
                p.sd.map(|sd| {
                    ErrorBarElement::new(
                        p.x,
                        p.y - sd,
                        p.y + sd,
                        px(8.0, s, 2),
                        color,
                        px(1.2, s, 1) as u32,
                    )
                })
            }))
            .map_err(&err)?;
    }
    Ok(())
}

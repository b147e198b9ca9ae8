//! Charts drawn with plotters: the shared rendering path (SVG into a string, PNG through an
//! in-memory RGB buffer), axis-range inference, and the small custom elements (markers,
//! legend glyphs) that every chart uses.

pub mod bar;
pub mod heatmap;
pub mod line;

use plotters::backend::DrawingBackend;
use plotters::coord::Shift;
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters_backend::{BackendCoord, DrawingErrorKind};
use serde::{Deserialize, Serialize};

use crate::style::{Rgb, ensure_fonts, scale_for};
use crate::{FigureError, raster};

/// Anything that renders to SVG text and PNG bytes.
pub trait Figure {
    /// SVG at the figure's natural size. Text is laid out with the embedded DejaVu metrics;
    /// the SVG names the family "DejaVu Sans".
    fn render_svg(&self) -> Result<String, FigureError>;
    /// PNG of `width`×`height` pixels; fonts and strokes scale with the smaller of the two
    /// ratios to the natural size.
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError>;
}

/// Where a chart's legend goes inside the plotting area.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LegendPosition {
    /// Upper left corner.
    UpperLeft,
    /// Upper right corner (the default).
    #[default]
    UpperRight,
    /// Right edge, halfway up (free where curves fall from the upper left to the lower
    /// right, and where an annotation is labelled at the top).
    MiddleRight,
    /// Lower left corner.
    LowerLeft,
    /// Lower right corner.
    LowerRight,
    /// No legend.
    Hidden,
}

impl LegendPosition {
    pub(crate) fn to_plotters(self) -> Option<SeriesLabelPosition> {
        match self {
            LegendPosition::UpperLeft => Some(SeriesLabelPosition::UpperLeft),
            LegendPosition::UpperRight => Some(SeriesLabelPosition::UpperRight),
            LegendPosition::MiddleRight => Some(SeriesLabelPosition::MiddleRight),
            LegendPosition::LowerLeft => Some(SeriesLabelPosition::LowerLeft),
            LegendPosition::LowerRight => Some(SeriesLabelPosition::LowerRight),
            LegendPosition::Hidden => None,
        }
    }
}

/// The internal drawing contract shared by every figure type.
pub(crate) trait Paint {
    /// "line chart \"title\"", used in error messages.
    fn figure_name(&self) -> String;
    /// Size of the SVG and the reference for scaling PNGs.
    fn natural_size(&self) -> (u32, u32);
    /// Rejects undrawable input before any drawing starts.
    fn validate(&self) -> Result<(), FigureError>;
    /// Draws onto a white root area; `scale` multiplies font sizes, margins and strokes.
    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        scale: f64,
    ) -> Result<(), FigureError>;
}

/// Maps any plotters error to [`FigureError::Draw`] for the named figure.
pub(crate) fn draw_err<E: std::fmt::Display>(figure: &str) -> impl Fn(E) -> FigureError + '_ {
    move |e| FigureError::Draw {
        figure: figure.to_string(),
        reason: e.to_string(),
    }
}

pub(crate) fn svg_of<P: Paint>(p: &P) -> Result<String, FigureError> {
    ensure_fonts()?;
    p.validate()?;
    let name = p.figure_name();
    let (w, h) = p.natural_size();
    scale_for(&name, (w, h), w, h)?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (w, h)).into_drawing_area();
        p.paint(&root, 1.0)?;
        root.present().map_err(draw_err(&name))?;
    }
    Ok(out)
}

pub(crate) fn png_of<P: Paint>(p: &P, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
    let buf = rgb_of(p, width, height)?;
    raster::encode_rgb(&p.figure_name(), &buf, width, height)
}

/// The figure painted into a packed 8-bit RGB buffer of `width`×`height` pixels on white:
/// the pixels [`png_of`] encodes.
pub(crate) fn rgb_of<P: Paint>(p: &P, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
    ensure_fonts()?;
    p.validate()?;
    let name = p.figure_name();
    let scale = scale_for(&name, p.natural_size(), width, height)?;
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        p.paint(&root, scale)?;
        root.present().map_err(draw_err(&name))?;
    }
    Ok(buf)
}

/// A font of `px` natural pixels in the embedded family, scaled.
pub(crate) fn font(px: f64, scale: f64) -> FontDesc<'static> {
    FontDesc::new(
        FontFamily::Name(crate::style::FONT_FAMILY),
        px * scale,
        FontStyle::Normal,
    )
}

/// Scaled integer pixel count, at least `min`.
pub(crate) fn px(natural: f64, scale: f64, min: i32) -> i32 {
    ((natural * scale).round() as i32).max(min)
}

/// Axis bounds `[lo, hi]` from data values with 5 % padding on each side; a degenerate span
/// is widened so that the axis never has zero length.
pub(crate) fn padded_bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return None;
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        let half = if lo.abs() > 0.0 { lo.abs() * 0.5 } else { 1.0 };
        return Some((lo - half, hi + half));
    }
    let pad = (hi - lo) * 0.05;
    Some((lo - pad, hi + pad))
}

/// Checks an explicitly given axis range.
pub(crate) fn check_range(figure: &str, field: &str, r: (f64, f64)) -> Result<(), FigureError> {
    if !r.0.is_finite() || !r.1.is_finite() || r.0 >= r.1 {
        return Err(FigureError::data(
            figure,
            field,
            format!(
                "range ({}, {}) is invalid; it needs two finite numbers with min < max",
                r.0, r.1
            ),
        ));
    }
    Ok(())
}

/// The grid and axis-label style every chart shares, applied to a mesh whose labels the
/// chart has configured.
pub(crate) fn style_mesh<'m, 'a, 'b, X, Y, DB>(
    mesh: &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>,
    s: f64,
) -> &'m mut plotters::chart::MeshStyle<'a, 'b, X, Y, DB>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    DB: DrawingBackend,
{
    mesh.label_style(font(15.0, s))
        .axis_desc_style(font(17.0, s))
        .max_light_lines(1)
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(215, 215, 215))
}

/// Draws the legend box of the series labelled so far at `pos`; `legend_w` is the width of
/// a legend glyph.
pub(crate) fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
    legend_w: i32,
    s: f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(pos)
        .margin(px(10.0, s, 2))
        .legend_area_size(legend_w + px(6.0, s, 1))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(15.0, s))
        .draw()
}

/// Shape drawn at each data point of a series.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Marker {
    /// No marker.
    None,
    /// Filled circle (the default).
    #[default]
    Circle,
    /// Filled square.
    Square,
    /// Filled upward triangle.
    Triangle,
    /// Filled diamond.
    Diamond,
    /// Diagonal cross (stroke only).
    Cross,
}

/// A marker at one data coordinate, drawn directly with backend primitives so that every
/// shape has one element type.
pub(crate) struct MarkerElement<C> {
    pub at: C,
    pub shape: Marker,
    pub radius: i32,
    pub color: Rgb,
    pub stroke: u32,
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a MarkerElement<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for MarkerElement<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _parent_dim: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        if let Some(p) = pos.next() {
            draw_marker(backend, p, self.shape, self.radius, self.color, self.stroke)?;
        }
        Ok(())
    }
}

pub(crate) fn draw_marker<DB: DrawingBackend>(
    backend: &mut DB,
    (x, y): BackendCoord,
    shape: Marker,
    r: i32,
    color: Rgb,
    stroke: u32,
) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
    let fill = color.to_plotters().filled();
    let line = color.to_plotters().stroke_width(stroke.max(1));
    match shape {
        Marker::None => Ok(()),
        Marker::Circle => backend.draw_circle((x, y), r.max(1) as u32, &fill, true),
        Marker::Square => backend.draw_rect((x - r, y - r), (x + r, y + r), &fill, true),
        Marker::Triangle => {
            let h = (f64::from(r) * 1.15).round() as i32;
            backend.fill_polygon(vec![(x, y - h), (x + h, y + r), (x - h, y + r)], &fill)
        }
        Marker::Diamond => {
            let d = (f64::from(r) * 1.3).round() as i32;
            backend.fill_polygon(vec![(x, y - d), (x + d, y), (x, y + d), (x - d, y)], &fill)
        }
        Marker::Cross => {
            backend.draw_line((x - r, y - r), (x + r, y + r), &line)?;
            backend.draw_line((x - r, y + r), (x + r, y - r), &line)
        }
    }
}

/// A legend entry's glyph: optionally a shaded swatch, a (dashed) line and a marker.
pub(crate) struct LegendGlyph {
    pub at: BackendCoord,
    pub color: Rgb,
    pub swatch: Option<Rgb>,
    pub line: Option<(u32, bool)>,
    pub marker: Marker,
    pub radius: i32,
    pub width: i32,
}

impl<'a> PointCollection<'a, BackendCoord> for &'a LegendGlyph {
    type Point = &'a BackendCoord;
    type IntoIter = std::iter::Once<&'a BackendCoord>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<DB: DrawingBackend> Drawable<DB> for LegendGlyph {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _parent_dim: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else {
            return Ok(());
        };
        let w = self.width;
        if let Some(sw) = self.swatch {
            let h = (w / 3).max(3);
            backend.draw_rect((x, y - h), (x + w, y + h), &sw.to_plotters().filled(), true)?;
        }
        if let Some((stroke, dashed)) = self.line {
            let style = self.color.to_plotters().stroke_width(stroke);
            if dashed {
                let seg = (w / 5).max(2);
                let mut s = 0;
                while s < w {
                    backend.draw_line((x + s, y), (x + (s + seg).min(w), y), &style)?;
                    s += 2 * seg;
                }
            } else {
                backend.draw_line((x, y), (x + w, y), &style)?;
            }
        }
        draw_marker(
            backend,
            (x + w / 2, y),
            self.marker,
            self.radius,
            self.color,
            2,
        )
    }
}

/// A vertical error bar from `(x, lo)` to `(x, hi)` with horizontal caps `cap` pixels wide.
pub(crate) struct ErrorBarElement {
    pub ends: [(f64, f64); 2],
    pub cap: i32,
    pub color: Rgb,
    pub stroke: u32,
}

impl ErrorBarElement {
    pub fn new(x: f64, lo: f64, hi: f64, cap: i32, color: Rgb, stroke: u32) -> Self {
        ErrorBarElement {
            ends: [(x, lo), (x, hi)],
            cap,
            color,
            stroke,
        }
    }
}

impl<'a> PointCollection<'a, (f64, f64)> for &'a ErrorBarElement {
    type Point = &'a (f64, f64);
    type IntoIter = std::slice::Iter<'a, (f64, f64)>;
    fn point_iter(self) -> Self::IntoIter {
        self.ends.iter()
    }
}

impl<DB: DrawingBackend> Drawable<DB> for ErrorBarElement {
    fn draw<I: Iterator<Item = BackendCoord>>(
        &self,
        pos: I,
        backend: &mut DB,
        _parent_dim: (u32, u32),
    ) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let pts: Vec<BackendCoord> = pos.collect();
        if let [(xa, ya), (xb, yb)] = pts[..] {
            let style = self.color.to_plotters().stroke_width(self.stroke);
            let half = self.cap / 2;
            backend.draw_line((xa, ya), (xb, yb), &style)?;
            backend.draw_line((xa - half, ya), (xa + half, ya), &style)?;
            backend.draw_line((xb - half, yb), (xb + half, yb), &style)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::tests::decode;
    use crate::{BarChart, BarGroup, LineChart, Point, Series};

    /// What a chart's PNG decodes to is exactly the buffer plotters painted, at the natural
    /// size and scaled up (the encoding loses nothing, whatever its settings).
    #[test]
    fn a_charts_png_decodes_to_the_painted_pixels() {
        let points = (0..40)
            .map(|i| Point::with_sd(i as f64, (i as f64 * 0.3).sin(), 0.1))
            .collect();
        let line = LineChart::new("round trip", "x", "y").with_series(Series::new("s", points));
        let bars = BarChart::new("bars", "x", "y", vec!["a".into(), "b".into()])
            .with_group(BarGroup::new("v", vec![1.0, 2.5]).with_errors(vec![0.2, 0.4]));
        for (w, h) in [line.natural_size(), (1080, 720)] {
            let (dw, dh, px) = decode(&png_of(&line, w, h).unwrap());
            assert_eq!((dw, dh), (w, h));
            assert!(px == rgb_of(&line, w, h).unwrap(), "line chart {w}x{h}");
        }
        let (w, h) = bars.natural_size();
        let (_, _, px) = decode(&png_of(&bars, w, h).unwrap());
        assert!(px == rgb_of(&bars, w, h).unwrap(), "bar chart");
    }
}

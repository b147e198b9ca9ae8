//! Shared look: the embedded font (registered once with plotters), the colour palette and
//! the scale factor that keeps text and strokes proportional when a figure is rendered at a
//! size other than its natural one.

use plotters::style::{FontStyle, RGBColor, register_font};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

use crate::FigureError;

/// Font family name under which DejaVu Sans is registered with plotters. SVG output names
/// this family in `font-family`; layout and PNG glyphs always use the embedded faces. The
/// name is specific so that another crate registering "sans-serif" cannot change our output.
pub const FONT_FAMILY: &str = "DejaVu Sans";

static FONT_STATE: OnceLock<Result<(), String>> = OnceLock::new();

/// Registers the embedded DejaVu Sans regular face exactly once per process. Only this one
/// face (~0.75 MB) is linked in: every figure uses regular text, and plotters falls back to
/// the regular face for other styles.
pub(crate) fn ensure_fonts() -> Result<(), FigureError> {
    FONT_STATE
        .get_or_init(|| {
            register_font(FONT_FAMILY, FontStyle::Normal, dejavu::sans::regular())
                .map_err(|_| "DejaVu Sans regular is not a valid font".to_string())
        })
        .clone()
        .map_err(FigureError::Font)
}

/// An sRGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    pub(crate) fn to_plotters(self) -> RGBColor {
        RGBColor(self.0, self.1, self.2)
    }

    /// `#rrggbb`, as used in DOT and CSS.
    pub fn hex(self) -> String {
        format!("#{:02x}{:02x}{:02x}", self.0, self.1, self.2)
    }

    /// This colour mixed with white; `amount` 0 keeps it, 1 gives white. Used for fills
    /// that must stay light enough to read black text on.
    pub fn lighten(self, amount: f64) -> Rgb {
        let t = amount.clamp(0.0, 1.0);
        let mix = |c: u8| (f64::from(c) + (255.0 - f64::from(c)) * t).round() as u8;
        Rgb(mix(self.0), mix(self.1), mix(self.2))
    }
}

/// The Okabe–Ito colour-blind-safe palette, in the order series and groups receive colours
/// (blue, vermillion, bluish green, orange, reddish purple, sky blue, yellow, black).
pub fn palette() -> [Rgb; 8] {
    [
        Rgb(0x00, 0x72, 0xB2),
        Rgb(0xD5, 0x5E, 0x00),
        Rgb(0x00, 0x9E, 0x73),
        Rgb(0xE6, 0x9F, 0x00),
        Rgb(0xCC, 0x79, 0xA7),
        Rgb(0x56, 0xB4, 0xE9),
        Rgb(0xF0, 0xE4, 0x42),
        Rgb(0x00, 0x00, 0x00),
    ]
}

/// The `i`-th palette colour, cycling.
pub(crate) fn palette_color(i: usize) -> Rgb {
    let p = palette();
    p[i % p.len()]
}

/// Grey used for annotations, grid lines and isolated nodes.
pub(crate) const ANNOTATION_GREY: Rgb = Rgb(0x55, 0x55, 0x55);

/// Validates an output size and returns the factor by which fonts and strokes grow relative
/// to the figure's natural size (the smaller of the two axis ratios, within [0.25, 8]).
pub(crate) fn scale_for(
    figure: &str,
    natural: (u32, u32),
    width: u32,
    height: u32,
) -> Result<f64, FigureError> {
    if !(16..=16384).contains(&width) || !(16..=16384).contains(&height) {
        return Err(FigureError::InvalidSize {
            figure: figure.to_string(),
            width,
            height,
        });
    }
    let sx = f64::from(width) / f64::from(natural.0.max(1));
    let sy = f64::from(height) / f64::from(natural.1.max(1));
    Ok(sx.min(sy).clamp(0.25, 8.0))
}

/// Formats a number for a label with at most `decimals` decimals, trimming trailing zeros
/// ("0.5", "12", "0.125"), and never printing "-0".
pub(crate) fn format_number(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".to_string() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_number_trims_and_avoids_negative_zero() {
        assert_eq!(format_number(0.5, 3), "0.5");
        assert_eq!(format_number(12.0, 2), "12");
        assert_eq!(format_number(-0.0001, 2), "0");
        assert_eq!(format_number(0.125, 3), "0.125");
    }

    #[test]
    fn lighten_reaches_white() {
        assert_eq!(Rgb(0, 100, 200).lighten(1.0), Rgb(255, 255, 255));
        assert_eq!(Rgb(0, 100, 200).lighten(0.0), Rgb(0, 100, 200));
    }

    #[test]
    fn size_limits_are_enforced() {
        assert!(scale_for("t", (720, 480), 8, 480).is_err());
        assert_eq!(scale_for("t", (720, 480), 1440, 960), Ok(2.0));
    }
}

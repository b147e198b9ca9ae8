//! Publishing a drawing: every figure a stage shows is one `figures::Figure` written as two
//! outputs, its SVG at the natural size and a PNG of a given size, with the stage's own
//! wording for a drawing error.

use engine::{StageContext, StageError};
use figures::{Figure, FigureError};

/// Writes `figure` as the output `svg` and, `width`×`height` pixels, as the output `png`.
pub(crate) fn output_figure(
    ctx: &mut StageContext<'_>,
    svg: &str,
    png: &str,
    figure: &impl Figure,
    (width, height): (u32, u32),
    error: impl Fn(FigureError) -> StageError,
) -> Result<(), StageError> {
    ctx.output(svg, figure.render_svg().map_err(&error)?.into_bytes())?;
    ctx.output(png, figure.render_png(width, height).map_err(&error)?)
}

//! The outputs stages publish in the project's two conventions, each said once as the spec
//! a kind declares and the function that writes it:
//!
//! * a result as tables: `markdown`, `csv` and `summary` (JSON) ([`table_outputs`],
//!   [`output_tables`]);
//! * a drawing (`figures::Figure`) as its SVG at the natural size and a PNG of a given
//!   size, `<name>_svg` and `<name>_png` ([`figure_outputs`], [`output_figure`]), with the
//!   stage's own wording for a drawing error.
//!
//! [`joined`] puts such groups and a kind's own specs into one spec table.

use engine::{InputSpec, OutputSpec, StageContext, StageError};
use figures::{Figure, FigureError};
use serde::Serialize;

/// The specs of what [`output_tables`] writes, each output's file and doc.
pub const fn table_outputs(
    markdown: (&'static str, &'static str),
    csv: (&'static str, &'static str),
    summary: (&'static str, &'static str),
) -> [OutputSpec; 3] {
    [
        OutputSpec::published("markdown", markdown.0, markdown.1),
        OutputSpec::published("csv", csv.0, csv.1),
        OutputSpec::published("summary", summary.0, summary.1),
    ]
}

/// Writes a result as the outputs [`table_outputs`] declares.
pub(crate) fn output_tables<T: Serialize>(
    ctx: &mut StageContext<'_>,
    markdown: String,
    csv: String,
    summary: &T,
) -> Result<(), StageError> {
    ctx.output("markdown", markdown.into_bytes())?;
    ctx.output("csv", csv.into_bytes())?;
    ctx.output_json("summary", summary)
}

/// The specs of a drawing written by [`output_figure`]: outputs `svg` (`files[0]`, `doc`)
/// and `png` (`files[1]`, "the same as PNG").
pub const fn figure_outputs(
    names: [&'static str; 2],
    files: [&'static str; 2],
    doc: &'static str,
) -> [OutputSpec; 2] {
    described_figure_outputs(names, files, [doc, "the same as PNG"])
}

/// [`figure_outputs`] with a doc of the PNG's own (its size, what it is drawn from).
pub const fn described_figure_outputs(
    [svg, png]: [&'static str; 2],
    [svg_file, png_file]: [&'static str; 2],
    [svg_doc, png_doc]: [&'static str; 2],
) -> [OutputSpec; 2] {
    [
        OutputSpec::published(svg, svg_file, svg_doc),
        OutputSpec::published(png, png_file, png_doc),
    ]
}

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

/// The specs of `parts` in order as one table of `N` (a build error unless they add up).
pub const fn joined<T: Copy + Placeholder, const N: usize>(parts: &[&[T]]) -> [T; N] {
    let mut out = [T::PLACEHOLDER; N];
    let (mut n, mut i) = (0, 0);
    while i < parts.len() {
        let mut j = 0;
        while j < parts[i].len() {
            assert!(n < N, "more specs than the table's length");
            out[n] = parts[i][j];
            n += 1;
            j += 1;
        }
        i += 1;
    }
    assert!(n == N, "fewer specs than the table's length");
    out
}

/// A value [`joined`] fills its table with before it copies the specs in.
pub trait Placeholder {
    const PLACEHOLDER: Self;
}

impl Placeholder for InputSpec {
    const PLACEHOLDER: Self = InputSpec::one("", "");
}

impl Placeholder for OutputSpec {
    const PLACEHOLDER: Self = OutputSpec::published("", "", "");
}

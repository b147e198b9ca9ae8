//! Deterministic figures for the pipeline: charts (SVG and PNG), graph drawings (our own
//! layered and state-transition layouts, no Graphviz), tables (Markdown and CSV) and one-file
//! HTML reports.
//!
//! The crate draws plain data structs and depends on no other project crate. Every output is
//! byte-deterministic: the same input gives the same bytes on every run and at any thread
//! count. Text metrics and glyphs come from the DejaVu Sans faces compiled into the binary
//! (registered with plotters under the family name [`FONT_FAMILY`]); no system font is read.
//!
//! Entry points:
//! * [`LineChart`], [`BarChart`], [`Heatmap`]: `render_svg()` and `render_png(w, h)`;
//! * [`GraphDrawing`]: `render_dag_svg()` (layered drawing of a Bayesian network, as the
//!   paper's Fig. 4), `render_transition_svg()` (state diagram), `to_dot()`;
//! * [`TransitionPanels`]: state diagrams on a grid with one title and legend (as Fig. 6);
//! * [`EpisodeStrip`]: a policy executed step by step as rows of frames (as Fig. 7);
//! * [`markdown_to_html`] with an [`AssetResolver`]: a self-contained HTML report;
//! * [`Table`]: rows rendered as aligned Markdown and RFC 4180 CSV.

mod base64;
mod chart;
mod error;
mod graph;
mod raster;
mod report;
mod strip;
mod style;
mod table;

pub use crate::base64::encode as base64_encode;
pub use chart::bar::{BarChart, BarGroup, TargetBand};
pub use chart::heatmap::{Heatmap, ValueFormat};
pub use chart::line::{Annotation, LineChart, LineStyle, Point, Series, SpreadStyle};
pub use chart::{Figure, LegendPosition, Marker};
pub use error::FigureError;
pub use graph::layered::{LayeredLayout, PlacedNode, RoutedEdge};
pub use graph::panels::TransitionPanels;
pub use graph::transition::{StateLayout, StatePlacement};
pub use graph::{DagView, Edge, GraphDrawing, Node, TransitionView};
pub use report::{
    Asset, AssetResolver, escape_html, heading_ids, markdown_to_html, slug, unresolved_images,
};
pub use strip::{EpisodeStrip, Glyph, GlyphShape, StripFrame, StripRow, StripStep};
pub use style::{FONT_FAMILY, Rgb, palette};
pub use table::{Align, Table, format_fixed, parse_csv};

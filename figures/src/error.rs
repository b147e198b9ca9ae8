//! The one error type of the crate: every message names the figure or table, the field and
//! what would be valid, so that a stage can pass it to the user unchanged.

use thiserror::Error;

/// Why a figure, drawing, table or report could not be produced.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FigureError {
    /// The figure's data is not drawable (NaN, empty, inconsistent lengths, bad range ...).
    #[error("{figure}: {field}: {reason}")]
    InvalidData {
        /// Which figure (kind and title).
        figure: String,
        /// Which field or element, e.g. `series "BIRL" point 3`.
        field: String,
        /// What is wrong and what would be valid.
        reason: String,
    },
    /// The requested raster or canvas size is unusable.
    #[error(
        "{figure}: image size {width}x{height} is invalid; width and height must be between 16 and 16384 pixels"
    )]
    InvalidSize {
        /// Which figure.
        figure: String,
        /// Requested width in pixels.
        width: u32,
        /// Requested height in pixels.
        height: u32,
    },
    /// A graph drawing refers to unknown nodes, repeats ids, or has a cycle where a DAG is needed.
    #[error("graph drawing \"{title}\": {reason}")]
    InvalidGraph {
        /// The drawing's title.
        title: String,
        /// What is wrong and what would be valid.
        reason: String,
    },
    /// A table row does not fit the header, or CSV text could not be parsed.
    #[error("table: {reason}")]
    InvalidTable {
        /// What is wrong, with the row or line number.
        reason: String,
    },
    /// The embedded font could not be registered with plotters (should not happen).
    #[error("embedded DejaVu font could not be registered with plotters: {0}")]
    Font(String),
    /// plotters reported an error while drawing.
    #[error("{figure}: drawing failed: {reason}")]
    Draw {
        /// Which figure.
        figure: String,
        /// The backend's message.
        reason: String,
    },
    /// The PNG encoder failed.
    #[error("{figure}: PNG encoding failed: {reason}")]
    Png {
        /// Which figure.
        figure: String,
        /// The encoder's message.
        reason: String,
    },
}

impl FigureError {
    pub(crate) fn data(figure: &str, field: impl Into<String>, reason: impl Into<String>) -> Self {
        FigureError::InvalidData {
            figure: figure.to_string(),
            field: field.into(),
            reason: reason.into(),
        }
    }
}

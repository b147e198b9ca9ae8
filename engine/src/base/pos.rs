//! Positions in a text file (the pipeline file): parsed values carry the line and column they
//! were written at, so that every later check can point at the offending spot.

use serde_saphyr::Spanned;

/// A 1-based line:column position in a file (0:0 when unknown).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pos {
    pub line: u32,
    pub col: u32,
}

impl Pos {
    pub fn of<T>(s: &Spanned<T>) -> Pos {
        Pos {
            line: s.referenced.line() as u32,
            col: s.referenced.column() as u32,
        }
    }
}

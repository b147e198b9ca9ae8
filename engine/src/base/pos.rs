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

/// The position of the first `needle` in `text` at or after `from` (a 1-based line:column
/// in characters, as the parser gives them), for pointing inside a scalar the parser
/// positions only as a whole (a placeholder inside a command line, say).
pub fn find_after(text: &str, from: Pos, needle: &str) -> Option<Pos> {
    if from.line == 0 || needle.is_empty() {
        return None;
    }
    let line_start: usize = text
        .split_inclusive('\n')
        .take(from.line as usize - 1)
        .map(str::len)
        .sum();
    let rest = text.get(line_start..)?;
    let start = line_start
        + rest
            .char_indices()
            .nth(from.col.saturating_sub(1) as usize)
            .map_or(rest.len(), |(i, _)| i);
    let at = start + text.get(start..)?.find(needle)?;
    let before = &text[..at];
    let line = before.matches('\n').count() as u32 + 1;
    let col_start = before.rfind('\n').map_or(0, |i| i + 1);
    Some(Pos {
        line,
        col: before[col_start..].chars().count() as u32 + 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_needle_is_found_from_a_position_on() {
        let text = "a: x {y}\nrun: >\n  cp {y} {z}\n";
        let at = |line, col| Pos { line, col };
        assert_eq!(find_after(text, at(1, 1), "{y}"), Some(at(1, 6)));
        // From the second line on, the first `{y}` is no longer seen.
        assert_eq!(find_after(text, at(2, 6), "{y}"), Some(at(3, 6)));
        assert_eq!(find_after(text, at(2, 6), "{z}"), Some(at(3, 10)));
        assert_eq!(find_after(text, at(2, 6), "{w}"), None);
        assert_eq!(find_after(text, at(0, 0), "{y}"), None);
        // Columns count characters, not bytes.
        assert_eq!(find_after("é: {y}", at(1, 1), "{y}"), Some(at(1, 4)));
    }
}

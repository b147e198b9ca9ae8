//! Result tables: one set of rows rendered both as Markdown (columns padded to equal width,
//! alignment markers) and as CSV with RFC 4180 quoting, plus the matching CSV parser so that
//! written tables can be read back.

use serde::{Deserialize, Serialize};

use crate::FigureError;

/// Horizontal alignment of a Markdown column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    /// Left-aligned (the default; text).
    #[default]
    Left,
    /// Right-aligned (numbers).
    Right,
    /// Centred.
    Center,
}

/// A table of text cells with a header row.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Table {
    headers: Vec<String>,
    align: Vec<Align>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with the given column headers, all columns left-aligned, no rows.
    pub fn new<I, S>(headers: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let headers: Vec<String> = headers.into_iter().map(Into::into).collect();
        let align = vec![Align::Left; headers.len()];
        Table {
            headers,
            align,
            rows: Vec::new(),
        }
    }

    /// Sets the alignment of every column.
    pub fn with_align(mut self, align: &[Align]) -> Result<Self, FigureError> {
        if align.len() != self.headers.len() {
            return Err(FigureError::InvalidTable {
                reason: format!(
                    "{} alignments given for {} columns; give one per column",
                    align.len(),
                    self.headers.len()
                ),
            });
        }
        self.align = align.to_vec();
        Ok(self)
    }

    /// Appends a row; it must have one cell per column.
    pub fn push_row<I, S>(&mut self, row: I) -> Result<(), FigureError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let row: Vec<String> = row.into_iter().map(Into::into).collect();
        if row.len() != self.headers.len() {
            return Err(FigureError::InvalidTable {
                reason: format!(
                    "row {} has {} cells but the header has {} columns ({})",
                    self.rows.len() + 1,
                    row.len(),
                    self.headers.len(),
                    self.headers.join(", ")
                ),
            });
        }
        self.rows.push(row);
        Ok(())
    }

    /// Column headers.
    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    /// Column alignments.
    pub fn align(&self) -> &[Align] {
        &self.align
    }

    /// Data rows (without the header).
    pub fn rows(&self) -> &[Vec<String>] {
        &self.rows
    }

    /// GitHub-style Markdown: every column padded to its widest cell (counted in characters),
    /// `|` in cells escaped as `\|` and line breaks turned into `<br>`.
    pub fn to_markdown(&self) -> String {
        let cells = |row: &[String]| -> Vec<String> { row.iter().map(|c| md_cell(c)).collect() };
        let header = cells(&self.headers);
        let body: Vec<Vec<String>> = self.rows.iter().map(|r| cells(r)).collect();
        let width: Vec<usize> = (0..self.headers.len())
            .map(|c| {
                std::iter::once(&header)
                    .chain(body.iter())
                    .map(|r| r[c].chars().count())
                    .max()
                    .unwrap_or(0)
                    .max(3)
            })
            .collect();
        let mut out = String::new();
        let line = |out: &mut String, row: &[String]| {
            out.push('|');
            for (c, cell) in row.iter().enumerate() {
                out.push(' ');
                out.push_str(&pad(cell, width[c], self.align[c]));
                out.push_str(" |");
            }
            out.push('\n');
        };
        line(&mut out, &header);
        out.push('|');
        for (c, w) in width.iter().enumerate() {
            let rule = match self.align[c] {
                Align::Left => format!(":{}", "-".repeat(w - 1)),
                Align::Right => format!("{}:", "-".repeat(w - 1)),
                Align::Center => format!(":{}:", "-".repeat(w - 2)),
            };
            out.push(' ');
            out.push_str(&rule);
            out.push_str(" |");
        }
        out.push('\n');
        for row in &body {
            line(&mut out, row);
        }
        out
    }

    /// CSV with RFC 4180 quoting: a field is quoted when it holds a comma, a double quote,
    /// CR or LF, or starts or ends with a space; quotes inside are doubled. Records end with
    /// LF (RFC 4180 says CRLF; LF keeps committed result files diff-friendly, and
    /// [`parse_csv`] and common readers accept both).
    pub fn to_csv(&self) -> String {
        let mut out = String::new();
        for row in std::iter::once(&self.headers).chain(self.rows.iter()) {
            for (c, field) in row.iter().enumerate() {
                if c > 0 {
                    out.push(',');
                }
                out.push_str(&csv_field(field));
            }
            out.push('\n');
        }
        out
    }

    /// Reads CSV text (first record is the header), e.g. one written by [`Table::to_csv`].
    /// Every record must have as many fields as the header.
    pub fn from_csv(text: &str) -> Result<Table, FigureError> {
        let mut records = parse_csv(text)?.into_iter();
        let headers = records.next().ok_or_else(|| FigureError::InvalidTable {
            reason: "CSV text is empty; the first record must be the header".to_string(),
        })?;
        let mut table = Table::new(headers);
        for r in records {
            table.push_row(r)?;
        }
        Ok(table)
    }
}

/// A number with exactly `decimals` decimals for a table cell; "-0.00" becomes "0.00" so
/// that a value that rounds to zero never shows a sign, and non-finite values print as
/// "NaN", "inf" or "-inf".
pub fn format_fixed(v: f64, decimals: usize) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn md_cell(c: &str) -> String {
    c.replace('|', "\\|")
        .replace("\r\n", "<br>")
        .replace(['\n', '\r'], "<br>")
}

fn pad(cell: &str, width: usize, align: Align) -> String {
    let fill = width.saturating_sub(cell.chars().count());
    match align {
        Align::Left => format!("{cell}{}", " ".repeat(fill)),
        Align::Right => format!("{}{cell}", " ".repeat(fill)),
        Align::Center => format!(
            "{}{cell}{}",
            " ".repeat(fill / 2),
            " ".repeat(fill - fill / 2)
        ),
    }
}

fn csv_field(field: &str) -> String {
    tabular::quote_field(field, ',')
}

/// Parses RFC 4180 CSV into records of fields (with the `tabular` crate, the workspace's
/// one CSV reader). Accepts CRLF or LF record ends, a byte-order mark and a missing final
/// line break; quoted fields may hold commas, doubled quotes and line breaks; an empty line
/// is a record of one empty field (a one-column table's empty cell). A broken quote is an
/// error naming the line and column.
pub fn parse_csv(text: &str) -> Result<Vec<Vec<String>>, FigureError> {
    let options = tabular::Options {
        empty_lines_are_records: true,
        ..tabular::Options::CSV
    };
    let records = tabular::records(text, &options).map_err(|e| FigureError::InvalidTable {
        reason: format!("CSV {e}"),
    })?;
    Ok(records.into_iter().map(|r| r.fields).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sample() -> Table {
        let mut t = Table::new(["action", "error (%)", "note"])
            .with_align(&[Align::Left, Align::Right, Align::Center])
            .unwrap();
        t.push_row(["grasp", "12.5", "a|b"]).unwrap();
        t.push_row(["tap", "9", "x"]).unwrap();
        t
    }

    #[test]
    fn markdown_columns_are_aligned_and_escaped() {
        let md = sample().to_markdown();
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0], "| action | error (%) | note |");
        assert_eq!(lines[1], "| :----- | --------: | :--: |");
        assert_eq!(lines[2], "| grasp  |      12.5 | a\\|b |");
        assert_eq!(lines[3], "| tap    |         9 |  x   |");
        let widths: Vec<usize> = lines.iter().map(|l| l.chars().count()).collect();
        assert!(widths.iter().all(|&w| w == widths[0]), "{widths:?}");
    }

    #[test]
    fn fixed_numbers_never_show_negative_zero() {
        assert_eq!(format_fixed(-0.0001, 2), "0.00");
        assert_eq!(format_fixed(-0.006, 2), "-0.01");
        assert_eq!(format_fixed(12.345, 1), "12.3");
        assert_eq!(format_fixed(-3.0, 0), "-3");
        assert_eq!(format_fixed(f64::NAN, 2), "NaN");
    }

    #[test]
    fn csv_quotes_only_where_needed() {
        let mut t = Table::new(["a", "b"]);
        t.push_row(["plain", "with, comma"]).unwrap();
        t.push_row(["say \"hi\"", "two\nlines"]).unwrap();
        assert_eq!(
            t.to_csv(),
            "a,b\nplain,\"with, comma\"\n\"say \"\"hi\"\"\",\"two\nlines\"\n"
        );
    }

    #[test]
    fn wrong_row_length_names_the_row() {
        let mut t = Table::new(["a", "b"]);
        let e = t.push_row(["1"]).unwrap_err().to_string();
        assert!(e.contains("row 1 has 1 cells"), "{e}");
    }

    #[test]
    fn parser_handles_crlf_empty_fields_and_missing_final_newline() {
        let r = parse_csv("a,b,c\r\n,\"\",x\r\n1,2,").unwrap();
        assert_eq!(
            r,
            vec![vec!["a", "b", "c"], vec!["", "", "x"], vec!["1", "2", ""],]
        );
    }

    #[test]
    fn parser_rejects_broken_quotes_with_line_numbers() {
        let e = parse_csv("a\n\"open").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = parse_csv("a\nb\"c\n").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = parse_csv("\"a\"b\n").unwrap_err().to_string();
        assert!(e.contains("after a closing quote"), "{e}");
    }

    proptest! {
        /// Any table of arbitrary text survives to_csv -> from_csv unchanged.
        #[test]
        fn csv_round_trip(
            cols in 1usize..5,
            cells in proptest::collection::vec("[a-z ,\"\r\n|é]{0,6}", 0..40),
        ) {
            let headers: Vec<String> = (0..cols).map(|c| format!("h{c}")).collect();
            let mut t = Table::new(headers);
            for chunk in cells.chunks(cols) {
                if chunk.len() == cols {
                    t.push_row(chunk.to_vec()).unwrap();
                }
            }
            let back = Table::from_csv(&t.to_csv()).unwrap();
            prop_assert_eq!(back, t);
        }
    }
}

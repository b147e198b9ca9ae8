//! Delimited text (CSV, TSV) as every reader of the workspace reads it: the trial tables,
//! the categorical data sets (`pipeline learn`, the imports), the demonstrations users write
//! and the result tables read back. The splitting is the `csv` crate's (RFC 4180 quoting:
//! a delimiter, a quote or a line break inside `"…"`, a doubled `""` for a quote; CRLF or LF
//! line ends; a missing final line end); this crate adds what its readers share:
//!
//! - each record with the line it starts on, so that an error can name it;
//! - a UTF-8 byte-order mark (spreadsheets write one) dropped before the first field;
//! - quoting checked strictly ([`QuoteError`], with line and column), where the `csv` crate
//!   would read a stray quote as text: a quote inside an unquoted field, text after a
//!   closing quote, a quoted field never closed (or, where fields may not span lines, not
//!   closed on its line);
//! - on request, fields trimmed (a quoted field after a space, `a, "b"`, is still quoted),
//!   blank lines and `#` comment lines skipped.
//!
//! Each reader keeps its own typed error and its own checks of what the fields mean; it
//! maps a [`QuoteError`] into its error, which names its file.

/// How a text is split into records.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Options {
    /// The field delimiter (`b','` or `b'\t'`).
    pub delimiter: u8,
    /// Trim spaces and tabs around every field (inside the quotes too), and skip lines that
    /// hold only whitespace.
    pub trim: bool,
    /// Skip lines whose first non-blank character is `#`.
    pub comments: bool,
    /// Whether a quoted field may hold a line break (a result table's cell may); when not, a
    /// quote left open at the end of its line is an error there, not a record that runs on.
    pub multiline_fields: bool,
    /// Read an empty line as a record of one empty field (a one-column table's empty cell),
    /// instead of skipping it.
    pub empty_lines_are_records: bool,
}

impl Options {
    /// Comma-separated, fields as written, quoted fields may span lines: RFC 4180 as the
    /// table writers write it.
    pub const CSV: Options = Options {
        delimiter: b',',
        trim: false,
        comments: false,
        multiline_fields: true,
        empty_lines_are_records: false,
    };

    /// Comma- or tab-separated data written by hand or by a spreadsheet or pandas: fields
    /// trimmed, blank lines skipped, one record a line.
    pub fn data(delimiter: u8) -> Options {
        Options {
            delimiter,
            trim: true,
            comments: false,
            multiline_fields: false,
            empty_lines_are_records: false,
        }
    }
}

/// One record: its fields and the line it starts on (1-based; a byte-order mark is not a
/// line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Record {
    pub line: u64,
    pub fields: Vec<String>,
}

/// Quoting the text breaks, at a 1-based line and column (in characters).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}, column {column}: {message}")]
pub struct QuoteError {
    pub line: u64,
    pub column: u64,
    pub message: String,
}

/// The records of `text`, in order.
pub fn records(text: &str, options: &Options) -> Result<Vec<Record>, QuoteError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(options.delimiter)
        .from_reader(text.as_bytes());
    let mut out = Vec::new();
    let mut record = csv::StringRecord::new();
    // Where the reader stands, where the last record's text ended (before its line end),
    // and the line there.
    let (mut at, mut last_end, mut line) = (0usize, 0usize, 1u64);
    loop {
        // Input is `&str`: the reader's only errors are invalid UTF-8, which it cannot meet.
        let more = reader.read_record(&mut record).unwrap_or(false);
        let end = (reader.position().byte() as usize).clamp(at, text.len());
        // The csv crate skips empty lines: this record's text starts after them.
        let raw = &text[at..end];
        at = end;
        let start = end - raw.trim_start_matches(['\r', '\n']).len();
        let start = if more { start } else { text.len() };
        let gap = &text[last_end..start];
        if options.empty_lines_are_records {
            // The first line end in the gap ends the last record; the others, empty lines.
            let ends = gap.matches('\n').count();
            let empty = if last_end == 0 && out.is_empty() {
                ends
            } else {
                ends.saturating_sub(1)
            };
            for k in 0..empty {
                out.push(Record {
                    line: line + (ends - empty + k) as u64,
                    fields: vec![String::new()],
                });
            }
        }
        line += gap.matches('\n').count() as u64;
        if !more {
            break;
        }
        let body = text[start..end].trim_end_matches(['\r', '\n']);
        last_end = start + body.len();
        let first_line = line;
        line += body.matches('\n').count() as u64;
        if (options.trim && body.trim().is_empty())
            || (options.comments && body.trim_start().starts_with('#'))
        {
            continue;
        }
        check_quotes(body, first_line, options)?;
        let fields = record
            .iter()
            .map(|f| {
                if options.trim {
                    unquote_trimmed(f.trim_matches([' ', '\t']))
                } else {
                    f.to_string()
                }
            })
            .collect();
        out.push(Record {
            line: first_line,
            fields,
        });
    }
    Ok(out)
}

/// A trimmed field that was quoted after a space (` "b"`, which the csv crate keeps as
/// text) without its quotes, its doubled quotes halved; any other field as it is.
fn unquote_trimmed(f: &str) -> String {
    match f.strip_prefix('"').and_then(|f| f.strip_suffix('"')) {
        Some(inner) => inner
            .replace("\"\"", "\"")
            .trim_matches([' ', '\t'])
            .to_string(),
        None => f.to_string(),
    }
}

/// Where the quote check stands in a record.
#[derive(Clone, Copy)]
enum At {
    FieldStart,
    /// Spaces before a field's first character (only with `trim`).
    Blank,
    Unquoted,
    /// Inside `"…"` opened at this line and column; `late` when spaces came before the
    /// quote (the csv crate then reads the field as text, and splits it at a delimiter).
    Quoted {
        line: u64,
        column: u64,
        late: bool,
    },
    AfterQuote {
        late: bool,
    },
    /// After a closing quote and spaces (only with `trim`).
    AfterQuoteBlank,
}

/// Checks the quoting of one record's text (`raw`, starting at `line`), as RFC 4180 has it.
fn check_quotes(raw: &str, mut line: u64, options: &Options) -> Result<(), QuoteError> {
    let delim = char::from(options.delimiter);
    let blank = |c: char| options.trim && (c == ' ' || c == '\t') && c != delim;
    let err = |line, column, message: &str| QuoteError {
        line,
        column,
        message: message.to_string(),
    };
    let mut state = At::FieldStart;
    let mut column = 0u64;
    for c in raw.chars() {
        column += 1;
        state = match (state, c) {
            (
                At::Quoted {
                    line: l,
                    column: col,
                    late,
                },
                '\n',
            ) => {
                if !options.multiline_fields || late {
                    return Err(err(l, col, "this quoted field is not closed on its line"));
                }
                line += 1;
                column = 0;
                At::Quoted {
                    line: l,
                    column: col,
                    late,
                }
            }
            (At::Quoted { late, .. }, '"') => At::AfterQuote { late },
            (At::Quoted { late: true, .. }, c) if c == delim => {
                return Err(err(
                    line,
                    column,
                    "a quoted field holding the delimiter must start with its quote (no space before it)",
                ));
            }
            (q @ At::Quoted { .. }, _) => q,
            (At::AfterQuote { late }, '"') => At::Quoted { line, column, late },
            (_, c) if c == delim => At::FieldStart,
            (At::FieldStart, '"') => At::Quoted {
                line,
                column,
                late: false,
            },
            (At::Blank, '"') => At::Quoted {
                line,
                column,
                late: true,
            },
            (At::FieldStart | At::Blank, c) if blank(c) => At::Blank,
            (At::Unquoted, '"') => {
                return Err(err(
                    line,
                    column,
                    "a quote inside an unquoted field (quote the whole field and double the quote)",
                ));
            }
            (At::FieldStart | At::Blank | At::Unquoted, _) => At::Unquoted,
            (At::AfterQuote { .. } | At::AfterQuoteBlank, c) if blank(c) || c == '\r' => {
                At::AfterQuoteBlank
            }
            (At::AfterQuote { .. } | At::AfterQuoteBlank, _) => {
                return Err(err(
                    line,
                    column,
                    "text after a closing quote (a quoted field ends at the delimiter or the line end)",
                ));
            }
        };
    }
    match state {
        At::Quoted {
            line: l,
            column: col,
            ..
        } if !options.multiline_fields => {
            Err(err(l, col, "this quoted field is not closed on its line"))
        }
        At::Quoted {
            line: l,
            column: col,
            ..
        } => Err(err(l, col, "this quoted field is never closed")),
        _ => Ok(()),
    }
}

/// A field as a CSV writer writes it: quoted (its quotes doubled) when it holds the
/// delimiter, a quote, a line break or leading or trailing spaces, else as it is.
pub fn quote_field(field: &str, delimiter: char) -> String {
    let needs_quotes = field.contains([delimiter, '"', '\r', '\n'])
        || field.starts_with(' ')
        || field.ends_with(' ');
    if needs_quotes {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

#[cfg(test)]
mod tests;

//! The reader against hand-written truth: what pandas and spreadsheets write (quoted fields
//! holding the delimiter, CRLF, a byte-order mark), the line each record starts on, and the
//! line and column of every quoting mistake.

use super::*;
use proptest::prelude::*;

fn fields(text: &str, options: &Options) -> Vec<(u64, Vec<String>)> {
    records(text, options)
        .unwrap()
        .into_iter()
        .map(|r| (r.line, r.fields))
        .collect()
}

fn row(line: u64, fs: &[&str]) -> (u64, Vec<String>) {
    (line, fs.iter().map(|f| f.to_string()).collect())
}

#[test]
fn what_pandas_writes_is_read_as_meant() {
    // pandas' to_csv quotes a field holding a comma or a quote; Excel adds a BOM and CRLF.
    let text = "\u{feff}name,note\r\n\"Smith, J.\",\"said \"\"hi\"\"\"\r\nplain,\r\n";
    assert_eq!(
        fields(text, &Options::data(b',')),
        [
            row(1, &["name", "note"]),
            row(2, &["Smith, J.", "said \"hi\""]),
            row(3, &["plain", ""]),
        ]
    );
}

#[test]
fn lines_are_counted_over_blank_lines_comments_and_multiline_fields() {
    let text = "a,b\n\n  \n# a comment, with a comma\n1,2\n\"x\ny\",3\nlast,4";
    let data = Options {
        comments: true,
        ..Options::data(b',')
    };
    assert_eq!(
        records(text, &data).unwrap_err(),
        QuoteError {
            line: 6,
            column: 1,
            message: "this quoted field is not closed on its line".into()
        }
    );
    let table = Options {
        comments: true,
        trim: true,
        ..Options::CSV
    };
    assert_eq!(
        fields(text, &table),
        [
            row(1, &["a", "b"]),
            row(5, &["1", "2"]),
            row(6, &["x\ny", "3"]),
            row(8, &["last", "4"]),
        ]
    );
}

#[test]
fn tabs_separate_and_fields_are_trimmed_but_quotes_still_count() {
    let text = "Exp\tAction\n 1 \t \"grasp\" \n";
    assert_eq!(
        fields(text, &Options::data(b'\t')),
        [row(1, &["Exp", "Action"]), row(2, &["1", "grasp"])]
    );
    // After a space, a quoted field is still unquoted, but cannot hold the delimiter.
    assert_eq!(
        fields("a, \"b\"\n", &Options::data(b',')),
        [row(1, &["a", "b"])]
    );
    let e = records("a, \"b, c\"\n", &Options::data(b',')).unwrap_err();
    assert_eq!((e.line, e.column), (1, 6), "{e}");
}

#[test]
fn quoting_mistakes_name_their_line_and_column() {
    let cases = [
        ("a,b\nc,d\"e\n", 2, 4, "a quote inside an unquoted field"),
        ("a,b\n\"c\"d,e\n", 2, 4, "text after a closing quote"),
        ("a,b\nc,\"d\n", 2, 3, "not closed on its line"),
        ("a,b\r\nc,\"d,e\r\nf,g\r\n", 2, 3, "not closed on its line"),
    ];
    for (text, line, column, needle) in cases {
        let e = records(text, &Options::data(b',')).unwrap_err();
        assert_eq!((e.line, e.column), (line, column), "{text:?}: {e}");
        assert!(e.message.contains(needle), "{text:?}: {e}");
    }
    // Where fields may span lines, a quote left open is reported where it opens.
    let e = records("h\n\"open", &Options::CSV).unwrap_err();
    assert_eq!((e.line, e.column), (2, 1));
    assert!(e.message.contains("never closed"), "{e}");
    // Untrimmed, a quote after a space is inside an unquoted field.
    let e = records("a, \"b\"\n", &Options::CSV).unwrap_err();
    assert_eq!((e.line, e.column), (1, 4));
}

#[test]
fn empty_lines_can_be_one_empty_field_each() {
    let opts = Options {
        empty_lines_are_records: true,
        ..Options::CSV
    };
    assert_eq!(
        fields("h\n\nx\n\n", &opts),
        [row(1, &["h"]), row(2, &[""]), row(3, &["x"]), row(4, &[""])]
    );
    assert_eq!(
        fields("\nh\r\n\r\n", &opts),
        [row(1, &[""]), row(2, &["h"]), row(3, &[""])]
    );
    assert_eq!(
        fields("h\n\nx\n", &Options::CSV),
        [row(1, &["h"]), row(3, &["x"])]
    );
}

#[test]
fn writers_quote_only_where_needed() {
    assert_eq!(quote_field("plain", ','), "plain");
    assert_eq!(quote_field("a,b", ','), "\"a,b\"");
    assert_eq!(quote_field("a,b", '\t'), "a,b");
    assert_eq!(quote_field("say \"hi\"", ','), "\"say \"\"hi\"\"\"");
    assert_eq!(quote_field(" padded", ','), "\" padded\"");
}

proptest! {
    /// Whatever the writer quotes, the reader gives back, line ends and all.
    #[test]
    fn written_fields_read_back(
        rows in proptest::collection::vec(
            proptest::collection::vec("[a-z ,\"\r\n\té]{0,6}", 2..4), 1..8),
        crlf in any::<bool>(),
    ) {
        let end = if crlf { "\r\n" } else { "\n" };
        let text: String = rows
            .iter()
            .map(|r| {
                let cells: Vec<String> = r.iter().map(|f| quote_field(f, ',')).collect();
                cells.join(",") + end
            })
            .collect();
        let back: Vec<Vec<String>> =
            records(&text, &Options::CSV).unwrap().into_iter().map(|r| r.fields).collect();
        prop_assert_eq!(back, rows);
    }
}

//! BIF (Bayesian Interchange Format) in the dialect written by pgmpy and used
//! by the bnlearn network repository: `network`, `variable` blocks with
//! `type discrete [ n ] { states };`, and `probability ( child | parents )`
//! blocks with labelled rows `(parent states) values;`, `table` and `default`
//! entries. `table` with parents follows pgmpy: child states slowest, parent
//! configurations fastest (last parent fastest). Numbers are written in Rust's
//! shortest round-trip form, so reading what was written gives the same bits.

use crate::dataset::Variable;
use crate::error::{Error, Result, join_names};
use crate::network::{Cpt, Network, ROW_SUM_TOLERANCE, describe_config};

/// A token, borrowing its text from the input (a 1.6 MB network is some 200,000 numbers:
/// no allocation per token).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Tok<'a> {
    Word(&'a str),
    Punct(char),
    /// The end of the input.
    End,
}

fn is_punct(c: char) -> bool {
    matches!(c, '{' | '}' | '(' | ')' | '[' | ']' | ',' | ';' | '|')
}

/// What a byte is to the lexer: part of a word, whitespace, punctuation, or the first
/// byte of a non-ASCII character (which may be Unicode whitespace).
#[derive(Clone, Copy, PartialEq)]
enum Class {
    Word,
    Space,
    Punct,
    NonAscii,
}

/// The class of every byte, looked up once per byte.
static CLASSES: [Class; 256] = {
    let mut t = [Class::Word; 256];
    let mut b = 0;
    while b < 256 {
        t[b] = match b as u8 {
            // char::is_whitespace for ASCII: tab, newline, vertical tab, form feed, CR, space.
            b'\t'..=b'\r' | b' ' => Class::Space,
            b'{' | b'}' | b'(' | b')' | b'[' | b']' | b',' | b';' | b'|' => Class::Punct,
            0x80..=0xff => Class::NonAscii,
            _ => Class::Word,
        };
        b += 1;
    }
    t
};

/// A token with where it starts: its line (1-based) and byte offset.
#[derive(Clone, Copy, Debug)]
struct Spanned<'a> {
    tok: Tok<'a>,
    line: usize,
    start: usize,
}

/// Reads tokens one at a time straight from the bytes of the input: whitespace and
/// comments skipped, newlines counted, words returned as slices of the input.
struct Lexer<'a> {
    text: &'a str,
    pos: usize,
    line: usize,
    /// Where the last token ended and its line (the end of the input is reported there).
    last_end: usize,
    last_line: usize,
    origin: &'a str,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str, origin: &'a str) -> Self {
        Lexer {
            text,
            pos: 0,
            line: 1,
            last_end: 0,
            last_line: 1,
            origin,
        }
    }

    /// The Unicode character starting at byte `i` (a non-ASCII lead byte).
    fn char_at(&self, i: usize) -> char {
        self.text[i..].chars().next().unwrap_or(' ')
    }

    /// The next token, after any whitespace and comments.
    fn next_token(&mut self) -> Result<Spanned<'a>> {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() {
            let b = bytes[self.pos];
            match CLASSES[b as usize] {
                Class::Space => {
                    self.line += usize::from(b == b'\n');
                    self.pos += 1;
                }
                Class::NonAscii if self.char_at(self.pos).is_whitespace() => {
                    self.pos += self.char_at(self.pos).len_utf8();
                }
                Class::Punct => {
                    self.pos += 1;
                    return Ok(self.token(Tok::Punct(char::from(b)), self.pos - 1));
                }
                _ if b == b'/' && bytes.get(self.pos + 1) == Some(&b'/') => {
                    self.pos += bytes[self.pos..]
                        .iter()
                        .position(|&c| c == b'\n')
                        .unwrap_or(bytes.len() - self.pos);
                }
                _ if b == b'/' && bytes.get(self.pos + 1) == Some(&b'*') => {
                    self.skip_block_comment()?;
                }
                // A lone '/' is part of a word (state names like "Asy/Patch").
                _ => {
                    let start = self.pos;
                    let first = if b < 0x80 {
                        1
                    } else {
                        self.char_at(start).len_utf8()
                    };
                    self.pos = self.word_end(start + first);
                    return Ok(self.token(Tok::Word(&self.text[start..self.pos]), start));
                }
            }
        }
        Ok(Spanned {
            tok: Tok::End,
            line: self.last_line,
            start: self.last_end,
        })
    }

    /// A token that started at byte `start` and ends at the current position.
    fn token(&mut self, tok: Tok<'a>, start: usize) -> Spanned<'a> {
        self.last_end = self.pos;
        self.last_line = self.line;
        Spanned {
            tok,
            line: self.line,
            start,
        }
    }

    /// The byte index where the word continuing at `i` ends (whitespace, punctuation or
    /// the end of the input).
    fn word_end(&self, mut i: usize) -> usize {
        let bytes = self.text.as_bytes();
        while i < bytes.len() {
            match CLASSES[bytes[i] as usize] {
                Class::Word => i += 1,
                Class::NonAscii => {
                    let c = self.char_at(i);
                    if c.is_whitespace() {
                        break;
                    }
                    i += c.len_utf8();
                }
                Class::Space | Class::Punct => break,
            }
        }
        i
    }

    /// Skips a `/* ... */` comment that starts at the current position.
    fn skip_block_comment(&mut self) -> Result<()> {
        let body = self.pos + 2;
        let Some(len) = self.text[body..].find("*/") else {
            return Err(Error::Parse {
                origin: self.origin.into(),
                line: self.line,
                column: Some(column_of(self.text, self.pos)),
                message: "unterminated /* comment".into(),
            });
        };
        let end = body + len + 2;
        self.line += self.text.as_bytes()[self.pos..end]
            .iter()
            .filter(|&&c| c == b'\n')
            .count();
        self.pos = end;
        Ok(())
    }
}

/// The 1-based column (in characters) of byte `offset` of `text`.
fn column_of(text: &str, offset: usize) -> usize {
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    text[line_start..offset].chars().count() + 1
}

/// A recursive-descent parser over the lexer, one token of look-ahead.
struct Parser<'a> {
    lexer: Lexer<'a>,
    cur: Spanned<'a>,
    origin: &'a str,
}

impl<'a> Parser<'a> {
    fn new(text: &'a str, origin: &'a str) -> Result<Self> {
        let mut lexer = Lexer::new(text, origin);
        let cur = lexer.next_token()?;
        Ok(Parser { lexer, cur, origin })
    }

    fn line(&self) -> usize {
        self.cur.line
    }

    /// An error at the current token, naming its line and column.
    fn err<T>(&self, message: impl Into<String>) -> Result<T> {
        Err(Error::Parse {
            origin: self.origin.into(),
            line: self.cur.line,
            column: Some(column_of(self.lexer.text, self.cur.start)),
            message: message.into(),
        })
    }

    fn peek(&self) -> Tok<'a> {
        self.cur.tok
    }

    /// Moves to the next token.
    fn advance(&mut self) -> Result<()> {
        self.cur = self.lexer.next_token()?;
        Ok(())
    }

    /// The current token; moves past it.
    fn next(&mut self) -> Result<Tok<'a>> {
        let t = self.cur.tok;
        self.advance()?;
        Ok(t)
    }

    fn word(&mut self, what: &str) -> Result<String> {
        self.word_str(what).map(str::to_string)
    }

    fn word_str(&mut self, what: &str) -> Result<&'a str> {
        match self.peek() {
            Tok::Word(w) => {
                self.advance()?;
                Ok(w)
            }
            Tok::Punct(p) => self.err(format!("expected {what}, found '{p}'")),
            Tok::End => self.err(format!("expected {what}, found the end of the input")),
        }
    }

    fn punct(&mut self, c: char) -> Result<()> {
        match self.peek() {
            Tok::Punct(p) if p == c => self.advance(),
            Tok::Punct(p) => self.err(format!("expected '{c}', found '{p}'")),
            Tok::Word(w) => self.err(format!("expected '{c}', found '{w}'")),
            Tok::End => self.err(format!("expected '{c}', found the end of the input")),
        }
    }

    fn is_punct(&self, c: char) -> bool {
        self.peek() == Tok::Punct(c)
    }

    /// Skips tokens up to and including the next ';'.
    fn skip_statement(&mut self) -> Result<()> {
        loop {
            match self.next()? {
                Tok::Punct(';') => return Ok(()),
                Tok::End => return self.err("expected ';' before the end of the input"),
                _ => {}
            }
        }
    }

    /// Skips a balanced `{ ... }` block (the opening brace is next).
    fn skip_block(&mut self) -> Result<()> {
        self.punct('{')?;
        let mut depth = 1;
        while depth > 0 {
            match self.next()? {
                Tok::Punct('{') => depth += 1,
                Tok::Punct('}') => depth -= 1,
                Tok::End => return self.err("unclosed '{' block"),
                _ => {}
            }
        }
        Ok(())
    }

    /// Numbers up to the next ';' (comma- or space-separated), appended to `out`.
    fn numbers_into(&mut self, out: &mut Vec<f64>) -> Result<()> {
        loop {
            match self.peek() {
                Tok::Punct(';') => return self.advance(),
                Tok::Punct(',') => self.advance()?,
                Tok::Word(w) => {
                    let Ok(v) = w.parse::<f64>() else {
                        return self.err(format!("'{w}' is not a number"));
                    };
                    out.push(v);
                    self.advance()?;
                }
                Tok::Punct(p) => return self.err(format!("expected a number, found '{p}'")),
                Tok::End => return self.err("expected ';' after the numbers"),
            }
        }
    }

    /// Numbers up to the next ';'.
    fn numbers(&mut self) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        self.numbers_into(&mut out)?;
        Ok(out)
    }
}

/// Where one labelled row of a probability block ends in the block's flat `states` and
/// `values` (it starts where the row before it ends), and the line it stood on.
struct RowSpan {
    states_end: usize,
    values_end: usize,
    line: usize,
}

struct ProbBlock<'a> {
    line: usize,
    child: String,
    parents: Vec<String>,
    /// Labelled rows, their parent states and values stored end to end (one allocation
    /// per block, not two per row).
    rows: Vec<RowSpan>,
    states: Vec<&'a str>,
    values: Vec<f64>,
    table: Option<(Vec<f64>, usize)>,
    default: Option<(Vec<f64>, usize)>,
}

/// Parses BIF text; `origin` names the input in error messages.
pub fn parse_bif(text: &str, origin: &str) -> Result<Network> {
    let mut p = Parser::new(text, origin)?;
    let mut variables: Vec<(Variable, usize)> = Vec::new();
    let mut blocks: Vec<ProbBlock> = Vec::new();
    loop {
        let line = p.line();
        match p.peek() {
            Tok::End => break,
            Tok::Word("network") => {
                p.advance()?;
                while !p.is_punct('{') {
                    if p.next()? == Tok::End {
                        return p.err("expected '{' after 'network'");
                    }
                }
                p.skip_block()?;
            }
            Tok::Word("variable") => {
                p.advance()?;
                let variable = p.variable_block(line)?;
                if let Some((_, prev)) = variables.iter().find(|(v, _)| v.name == variable.name) {
                    return Err(Error::Parse {
                        origin: origin.into(),
                        line,
                        column: None,
                        message: format!(
                            "variable '{}' is declared twice (first on line {prev})",
                            variable.name
                        ),
                    });
                }
                variables.push((variable, line));
            }
            Tok::Word("probability") => {
                p.advance()?;
                blocks.push(p.probability_block(line)?);
            }
            Tok::Word(w) => {
                return p.err(format!(
                    "unexpected '{w}'; expected 'network', 'variable' or 'probability'"
                ));
            }
            Tok::Punct(c) => return p.err(format!("unexpected '{c}'")),
        }
    }
    build_network(variables, blocks, origin)
}

impl<'a> Parser<'a> {
    /// Words up to the `close` punctuation (not consumed), commas between them skipped.
    fn words_until(&mut self, close: char, what: &str) -> Result<Vec<&'a str>> {
        let mut out = Vec::new();
        self.words_into(close, what, &mut out)?;
        Ok(out)
    }

    /// [`Parser::words_until`], appending to `out`.
    fn words_into(&mut self, close: char, what: &str, out: &mut Vec<&'a str>) -> Result<()> {
        while !self.is_punct(close) {
            if self.is_punct(',') {
                self.advance()?;
                continue;
            }
            out.push(self.word_str(what)?);
        }
        Ok(())
    }

    /// `name { type discrete [ n ] { states }; property ...; }` after the `variable`
    /// keyword, which stood on `line`.
    fn variable_block(&mut self, line: usize) -> Result<Variable> {
        let name = self.word("a variable name")?;
        self.punct('{')?;
        let mut states: Option<Vec<String>> = None;
        while !self.is_punct('}') {
            let key = self.word("'type' or 'property'")?;
            match key.as_str() {
                "type" => states = Some(self.discrete_states(&name)?),
                "property" => self.skip_statement()?,
                other => {
                    return self.err(format!(
                        "unexpected '{other}' in variable '{name}'; expected 'type' or 'property'"
                    ));
                }
            }
        }
        self.punct('}')?;
        let Some(states) = states else {
            return Err(Error::Parse {
                origin: self.origin.into(),
                line,
                column: None,
                message: format!("variable '{name}' has no 'type discrete' line"),
            });
        };
        Ok(Variable::new(name, states))
    }

    /// `discrete [ n ] { states };` after `type`: the states, as many as declared.
    fn discrete_states(&mut self, name: &str) -> Result<Vec<String>> {
        let kind = self.word("'discrete'")?;
        if kind != "discrete" {
            return self.err(format!(
                "variable '{name}' has type '{kind}'; only 'discrete' is supported"
            ));
        }
        self.punct('[')?;
        let count = self.word("the number of states")?;
        let Ok(count) = count.parse::<usize>() else {
            return self.err(format!("'{count}' is not a number of states"));
        };
        self.punct(']')?;
        self.punct('{')?;
        let states: Vec<String> = self
            .words_until('}', "a state name")?
            .into_iter()
            .map(str::to_string)
            .collect();
        self.punct('}')?;
        self.punct(';')?;
        if states.len() != count {
            return self.err(format!(
                "variable '{name}' declares [ {count} ] states but lists {}",
                states.len()
            ));
        }
        Ok(states)
    }

    /// `( child | parents ) { rows, table, default, property }` after the `probability`
    /// keyword, which stood on `line`.
    fn probability_block(&mut self, line: usize) -> Result<ProbBlock<'a>> {
        self.punct('(')?;
        let child = self.word("the variable name")?;
        if self.is_punct('|') {
            self.advance()?;
        }
        let parents = self.words_until(')', "a parent name")?;
        self.punct(')')?;
        self.punct('{')?;
        let mut block = ProbBlock {
            line,
            child,
            parents: parents.into_iter().map(str::to_string).collect(),
            rows: Vec::new(),
            states: Vec::new(),
            values: Vec::new(),
            table: None,
            default: None,
        };
        while !self.is_punct('}') {
            let row_line = self.line();
            if self.is_punct('(') {
                self.advance()?;
                self.words_into(')', "a parent state", &mut block.states)?;
                self.punct(')')?;
                self.numbers_into(&mut block.values)?;
                block.rows.push(RowSpan {
                    states_end: block.states.len(),
                    values_end: block.values.len(),
                    line: row_line,
                });
                continue;
            }
            let key = self.word("'(', 'table', 'default' or 'property'")?;
            match key.as_str() {
                "table" => block.table = Some((self.numbers()?, row_line)),
                "default" => block.default = Some((self.numbers()?, row_line)),
                "property" => self.skip_statement()?,
                other => {
                    return self.err(format!(
                        "unexpected '{other}' in probability block of '{}'",
                        block.child
                    ));
                }
            }
        }
        self.punct('}')?;
        Ok(block)
    }
}

fn build_network(
    variables: Vec<(Variable, usize)>,
    blocks: Vec<ProbBlock<'_>>,
    origin: &str,
) -> Result<Network> {
    let vars: Vec<Variable> = variables.into_iter().map(|(v, _)| v).collect();
    let builder = Builder {
        vars: &vars,
        origin,
    };
    if vars.is_empty() {
        return Err(builder.perr(1, "no variables are declared".into()));
    }
    let mut cpts: Vec<Option<(Cpt, usize)>> = vec![None; vars.len()];
    for b in blocks {
        let j = builder.index(&b.child, b.line, "probability of")?;
        if let Some((_, prev)) = &cpts[j] {
            return Err(builder.perr(
                b.line,
                format!(
                    "'{}' has a second probability block (first on line {prev})",
                    b.child
                ),
            ));
        }
        cpts[j] = Some((builder.cpt(&b, j)?, b.line));
    }
    let mut out = Vec::with_capacity(vars.len());
    for (j, c) in cpts.into_iter().enumerate() {
        match c {
            Some((cpt, _)) => out.push(cpt),
            None => {
                return Err(builder.perr(
                    1,
                    format!("variable '{}' has no probability block", vars[j].name),
                ));
            }
        }
    }
    Network::new(vars, out).map_err(|e| match e {
        Error::InvalidNetwork(m) => Error::InvalidNetwork(format!("{origin}: {m}")),
        other => other,
    })
}

/// Turns probability blocks into CPTs of the declared variables.
struct Builder<'v> {
    vars: &'v [Variable],
    origin: &'v str,
}

/// One block's cells as they are filled: a value per (parent configuration, child state),
/// and the line each configuration's values came from.
struct Cells {
    values: Vec<Option<f64>>,
    row_line: Vec<usize>,
}

impl Builder<'_> {
    fn perr(&self, line: usize, message: String) -> Error {
        Error::Parse {
            origin: self.origin.into(),
            line,
            column: None,
            message,
        }
    }

    fn index(&self, name: &str, line: usize, what: &str) -> Result<usize> {
        self.vars
            .iter()
            .position(|v| v.name == name)
            .ok_or_else(|| {
                let names: Vec<&str> = self.vars.iter().map(|v| v.name.as_str()).collect();
                self.perr(
                    line,
                    format!(
                        "{what} '{name}' is not a declared variable; declared: {}",
                        join_names(&names)
                    ),
                )
            })
    }

    /// The CPT of variable `j` from its block.
    fn cpt(&self, b: &ProbBlock<'_>, j: usize) -> Result<Cpt> {
        let parents = self.parents(b, j)?;
        let r = self.vars[j].cardinality();
        self.check_size(b, &parents, r)?;
        let q: usize = parents
            .iter()
            .map(|&p| self.vars[p].cardinality())
            .product();
        let mut cells = Cells {
            values: vec![None; q * r],
            row_line: vec![b.line; q],
        };
        self.fill_default_and_table(b, &mut cells, q, r)?;
        self.fill_rows(b, &parents, &mut cells, r)?;
        let filled = self.checked_rows(b, &parents, &cells, r)?;
        Ok(Cpt::new(parents, filled))
    }

    /// The parents of variable `j`: declared, not `j` itself, none twice.
    fn parents(&self, b: &ProbBlock<'_>, j: usize) -> Result<Vec<usize>> {
        let vars = self.vars;
        let parents: Vec<usize> = b
            .parents
            .iter()
            .map(|p| self.index(p, b.line, "parent"))
            .collect::<Result<_>>()?;
        if let Some(&p) = parents.iter().find(|&&p| p == j) {
            return Err(self.perr(
                b.line,
                format!("'{}' is listed as its own parent", vars[p].name),
            ));
        }
        for (k, &p) in parents.iter().enumerate() {
            if parents[..k].contains(&p) {
                return Err(self.perr(
                    b.line,
                    format!("'{}' lists parent '{}' twice", b.child, vars[p].name),
                ));
            }
        }
        Ok(parents)
    }

    /// Bounded before anything is allocated: a row naming 40 binary parents asks for 2^41
    /// cells.
    fn check_size(&self, b: &ProbBlock<'_>, parents: &[usize], r: usize) -> Result<()> {
        let vars = self.vars;
        let mut cells: Option<usize> = Some(r);
        for &p in parents {
            cells = cells
                .and_then(|c| c.checked_mul(vars[p].cardinality()))
                .filter(|&c| c <= crate::network::MAX_CPT_CELLS);
        }
        if cells.is_some() {
            return Ok(());
        }
        let exact: f64 = parents
            .iter()
            .map(|&p| vars[p].cardinality() as f64)
            .product::<f64>()
            * r as f64;
        Err(self.perr(
            b.line,
            format!(
                "the table of '{}' with its {} parents would have {exact:.3e} cells (about {:.1} GiB while parsed); at most {} cells are allowed",
                b.child,
                parents.len(),
                exact * 16.0 / f64::from(1u32 << 30),
                crate::network::MAX_CPT_CELLS
            ),
        ))
    }

    /// The `default` row into every configuration, then the `table` over all of them.
    fn fill_default_and_table(
        &self,
        b: &ProbBlock<'_>,
        cells: &mut Cells,
        q: usize,
        r: usize,
    ) -> Result<()> {
        if let Some((d, line)) = &b.default {
            if d.len() != r {
                return Err(self.perr(
                    *line,
                    format!(
                        "default row of '{}' has {} values; it needs {r}",
                        b.child,
                        d.len()
                    ),
                ));
            }
            for (k, v) in cells.values.iter_mut().enumerate() {
                *v = Some(d[k % r]);
            }
            cells.row_line.fill(*line);
        }
        if let Some((t, line)) = &b.table {
            if t.len() != q * r {
                return Err(self.perr(
                    *line,
                    format!(
                        "table of '{}' has {} values; with its parents it needs {}",
                        b.child,
                        t.len(),
                        q * r
                    ),
                ));
            }
            // pgmpy layout: child state slowest, parent configuration fastest.
            for k in 0..r {
                for cfg in 0..q {
                    cells.values[cfg * r + k] = Some(t[k * q + cfg]);
                }
            }
            cells.row_line.fill(*line);
        }
        Ok(())
    }

    /// The labelled rows, each over its parent configuration (at most once each).
    fn fill_rows(
        &self,
        b: &ProbBlock<'_>,
        parents: &[usize],
        cells: &mut Cells,
        r: usize,
    ) -> Result<()> {
        let mut seen_rows = vec![0usize; cells.row_line.len()];
        let (mut states_start, mut values_start) = (0, 0);
        let mut next_cfg = 0;
        for span in &b.rows {
            let states = &b.states[states_start..span.states_end];
            let row = &b.values[values_start..span.values_end];
            let line = &span.line;
            (states_start, values_start) = (span.states_end, span.values_end);
            let cfg = self.row_config(b, parents, states, *line, next_cfg)?;
            next_cfg = cfg + 1;
            if seen_rows[cfg] != 0 {
                return Err(self.perr(
                    *line,
                    format!(
                        "row ({}) of '{}' is given twice (first on line {})",
                        states.join(", "),
                        b.child,
                        seen_rows[cfg]
                    ),
                ));
            }
            seen_rows[cfg] = *line;
            if row.len() != r {
                return Err(self.perr(
                    *line,
                    format!(
                        "row of '{}' has {} values; it needs {r}",
                        b.child,
                        row.len()
                    ),
                ));
            }
            for (k, &v) in row.iter().enumerate() {
                cells.values[cfg * r + k] = Some(v);
            }
            cells.row_line[cfg] = *line;
        }
        Ok(())
    }

    /// The parent configuration a labelled row names (last parent fastest). Rows usually
    /// come in that order, so each parent's state in configuration `hint` (the one after
    /// the previous row's) is compared first, before the linear search of its states.
    fn row_config(
        &self,
        b: &ProbBlock<'_>,
        parents: &[usize],
        states: &[&str],
        line: usize,
        hint: usize,
    ) -> Result<usize> {
        if states.len() != parents.len() {
            return Err(self.perr(
                line,
                format!(
                    "row of '{}' names {} parent states; there are {} parents",
                    b.child,
                    states.len(),
                    parents.len()
                ),
            ));
        }
        let mut cfg = 0;
        // Configurations per state of the parent at hand (all of them before the first).
        let mut stride: usize = parents
            .iter()
            .map(|&p| self.vars[p].cardinality())
            .product();
        for (&pv, s) in parents.iter().zip(states) {
            let v = &self.vars[pv];
            stride /= v.cardinality().max(1);
            let guess = (hint / stride.max(1)) % v.cardinality().max(1);
            if v.states.get(guess).is_some_and(|g| g == s) {
                cfg = cfg * v.cardinality() + guess;
                continue;
            }
            let si = v.state_index(s).ok_or_else(|| {
                self.perr(
                    line,
                    format!(
                        "'{s}' is not a state of '{}'; states: {}",
                        v.name,
                        join_names(&v.states)
                    ),
                )
            })?;
            cfg = cfg * v.cardinality() + si;
        }
        Ok(cfg)
    }

    /// Every cell filled, every row a probability distribution.
    fn checked_rows(
        &self,
        b: &ProbBlock<'_>,
        parents: &[usize],
        cells: &Cells,
        r: usize,
    ) -> Result<Vec<f64>> {
        let mut filled = Vec::with_capacity(cells.values.len());
        for (cell, v) in cells.values.iter().enumerate() {
            match v {
                Some(v) => filled.push(*v),
                None => {
                    return Err(self.perr(
                        b.line,
                        format!(
                            "'{}' has no values for the parent configuration ({}); add the row or a default",
                            b.child,
                            describe_config(self.vars, parents, cell / r)
                        ),
                    ));
                }
            }
        }
        for (cfg, row) in filled.chunks_exact(r).enumerate() {
            let sum: f64 = row.iter().sum();
            if row.iter().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(self.perr(
                    cells.row_line[cfg],
                    format!(
                        "'{}': probabilities must be finite and non-negative, got {row:?}",
                        b.child
                    ),
                ));
            }
            if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
                return Err(self.perr(
                    cells.row_line[cfg],
                    format!(
                        "'{}' given ({}): the probabilities sum to {sum}, not 1",
                        b.child,
                        describe_config(self.vars, parents, cfg)
                    ),
                ));
            }
        }
        Ok(filled)
    }
}

/// Whether a name can be written as one BIF token.
fn writable(name: &str) -> bool {
    !name.is_empty()
        && !name.chars().any(|c| c.is_whitespace() || is_punct(c))
        && !name.starts_with("//")
        && !name.starts_with("/*")
}

/// Writes BIF: variables and probability blocks in network order, rows in
/// parent-configuration order (last parent fastest).
pub fn write_bif(net: &Network, network_name: &str) -> Result<String> {
    let vars = net.variables();
    for v in vars {
        for name in std::iter::once(&v.name).chain(&v.states) {
            if !writable(name) {
                return Err(Error::InvalidNetwork(format!(
                    "'{name}' (variable '{}') cannot be written to BIF: names may not contain \
                     spaces or any of {{ }} ( ) [ ] , ; |",
                    v.name
                )));
            }
        }
    }
    let name = if writable(network_name) {
        network_name
    } else {
        "unknown"
    };
    let mut out = format!("network {name} {{\n}}\n");
    for v in vars {
        out.push_str(&format!(
            "variable {} {{\n  type discrete [ {} ] {{ {} }};\n}}\n",
            v.name,
            v.cardinality(),
            v.states.join(", ")
        ));
    }
    for (j, v) in vars.iter().enumerate() {
        let cpt = net.cpt(j);
        let r = v.cardinality();
        if cpt.parents().is_empty() {
            out.push_str(&format!(
                "probability ( {} ) {{\n  table {};\n}}\n",
                v.name,
                format_values(cpt.values())
            ));
            continue;
        }
        let parent_names: Vec<&str> = cpt
            .parents()
            .iter()
            .map(|&p| vars[p].name.as_str())
            .collect();
        out.push_str(&format!(
            "probability ( {} | {} ) {{\n",
            v.name,
            parent_names.join(", ")
        ));
        let q = cpt.values().len() / r;
        for cfg in 0..q {
            let mut states = vec![""; cpt.parents().len()];
            let mut rest = cfg;
            for (k, &p) in cpt.parents().iter().enumerate().rev() {
                let c = vars[p].cardinality();
                states[k] = &vars[p].states[rest % c];
                rest /= c;
            }
            out.push_str(&format!(
                "  ({}) {};\n",
                states.join(", "),
                format_values(cpt.row(cfg, r))
            ));
        }
        out.push_str("}\n");
    }
    Ok(out)
}

fn format_values(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format!("{v:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

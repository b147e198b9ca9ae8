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
}

fn is_punct(c: char) -> bool {
    matches!(c, '{' | '}' | '(' | ')' | '[' | ']' | ',' | ';' | '|')
}

fn tokenize<'a>(text: &'a str, origin: &str) -> Result<Vec<(Tok<'a>, usize)>> {
    let mut out = Vec::with_capacity(text.len() / 8);
    let mut line = 1;
    let mut chars = text.char_indices().peekable();
    // Consumes the rest of the current word (up to whitespace or punctuation) and returns
    // the byte index where it ends.
    let word_end = |chars: &mut std::iter::Peekable<std::str::CharIndices<'a>>| {
        while let Some(&(_, d)) = chars.peek() {
            if d.is_whitespace() || is_punct(d) {
                break;
            }
            chars.next();
        }
        chars.peek().map_or(text.len(), |&(j, _)| j)
    };
    while let Some(&(i, c)) = chars.peek() {
        if c == '\n' {
            line += 1;
            chars.next();
        } else if c.is_whitespace() {
            chars.next();
        } else if c == '/' {
            chars.next();
            match chars.peek().map(|&(_, d)| d) {
                Some('/') => {
                    while let Some(&(_, d)) = chars.peek() {
                        if d == '\n' {
                            break;
                        }
                        chars.next();
                    }
                }
                Some('*') => {
                    let start = line;
                    chars.next();
                    let mut prev = ' ';
                    loop {
                        match chars.next().map(|(_, d)| d) {
                            Some('\n') => {
                                line += 1;
                                prev = '\n';
                            }
                            Some('/') if prev == '*' => break,
                            Some(d) => prev = d,
                            None => {
                                return Err(Error::Parse {
                                    origin: origin.into(),
                                    line: start,
                                    message: "unterminated /* comment".into(),
                                });
                            }
                        }
                    }
                }
                _ => {
                    // A lone '/' is part of a word (state names like "Asy/Patch").
                    let end = word_end(&mut chars);
                    out.push((Tok::Word(&text[i..end]), line));
                }
            }
        } else if is_punct(c) {
            out.push((Tok::Punct(c), line));
            chars.next();
        } else {
            let end = word_end(&mut chars);
            out.push((Tok::Word(&text[i..end]), line));
        }
    }
    Ok(out)
}

struct Parser<'a> {
    toks: Vec<(Tok<'a>, usize)>,
    pos: usize,
    origin: &'a str,
}

impl<'a> Parser<'a> {
    fn line(&self) -> usize {
        self.toks
            .get(self.pos)
            .or(self.toks.last())
            .map_or(1, |t| t.1)
    }

    fn err<T>(&self, message: impl Into<String>) -> Result<T> {
        Err(Error::Parse {
            origin: self.origin.into(),
            line: self.line(),
            message: message.into(),
        })
    }

    fn peek(&self) -> Option<&Tok<'a>> {
        self.toks.get(self.pos).map(|t| &t.0)
    }

    fn next(&mut self) -> Option<Tok<'a>> {
        let t = self.toks.get(self.pos).map(|t| t.0);
        self.pos += 1;
        t
    }

    fn word(&mut self, what: &str) -> Result<String> {
        self.word_str(what).map(str::to_string)
    }

    fn word_str(&mut self, what: &str) -> Result<&'a str> {
        match self.peek().copied() {
            Some(Tok::Word(w)) => {
                self.pos += 1;
                Ok(w)
            }
            Some(Tok::Punct(p)) => self.err(format!("expected {what}, found '{p}'")),
            None => self.err(format!("expected {what}, found the end of the input")),
        }
    }

    fn punct(&mut self, c: char) -> Result<()> {
        match self.peek() {
            Some(Tok::Punct(p)) if *p == c => {
                self.pos += 1;
                Ok(())
            }
            Some(Tok::Punct(p)) => self.err(format!("expected '{c}', found '{p}'")),
            Some(Tok::Word(w)) => self.err(format!("expected '{c}', found '{w}'")),
            None => self.err(format!("expected '{c}', found the end of the input")),
        }
    }

    fn is_punct(&self, c: char) -> bool {
        matches!(self.peek(), Some(Tok::Punct(p)) if *p == c)
    }

    /// Skips tokens up to and including the next ';'.
    fn skip_statement(&mut self) -> Result<()> {
        loop {
            match self.next() {
                Some(Tok::Punct(';')) => return Ok(()),
                Some(_) => {}
                None => return self.err("expected ';' before the end of the input"),
            }
        }
    }

    /// Skips a balanced `{ ... }` block (the opening brace is next).
    fn skip_block(&mut self) -> Result<()> {
        self.punct('{')?;
        let mut depth = 1;
        while depth > 0 {
            match self.next() {
                Some(Tok::Punct('{')) => depth += 1,
                Some(Tok::Punct('}')) => depth -= 1,
                Some(_) => {}
                None => return self.err("unclosed '{' block"),
            }
        }
        Ok(())
    }

    /// Numbers up to the next ';' (comma- or space-separated).
    fn numbers(&mut self) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        loop {
            match self.peek() {
                Some(Tok::Punct(';')) => {
                    self.pos += 1;
                    return Ok(out);
                }
                Some(Tok::Punct(',')) => self.pos += 1,
                Some(Tok::Word(w)) => {
                    let Ok(v) = w.parse::<f64>() else {
                        return self.err(format!("'{w}' is not a number"));
                    };
                    out.push(v);
                    self.pos += 1;
                }
                Some(Tok::Punct(p)) => return self.err(format!("expected a number, found '{p}'")),
                None => return self.err("expected ';' after the numbers"),
            }
        }
    }
}

struct ProbBlock<'a> {
    line: usize,
    child: String,
    parents: Vec<String>,
    /// Labelled rows: (parent states, values, line).
    rows: Vec<(Vec<&'a str>, Vec<f64>, usize)>,
    table: Option<(Vec<f64>, usize)>,
    default: Option<(Vec<f64>, usize)>,
}

/// Parses BIF text; `origin` names the input in error messages.
pub fn parse_bif(text: &str, origin: &str) -> Result<Network> {
    let mut p = Parser {
        toks: tokenize(text, origin)?,
        pos: 0,
        origin,
    };
    let mut variables: Vec<(Variable, usize)> = Vec::new();
    let mut blocks: Vec<ProbBlock> = Vec::new();
    while let Some(tok) = p.peek().copied() {
        let line = p.line();
        match tok {
            Tok::Word("network") => {
                p.pos += 1;
                while !p.is_punct('{') {
                    if p.next().is_none() {
                        return p.err("expected '{' after 'network'");
                    }
                }
                p.skip_block()?;
            }
            Tok::Word("variable") => {
                p.pos += 1;
                let variable = p.variable_block(line)?;
                if let Some((_, prev)) = variables.iter().find(|(v, _)| v.name == variable.name) {
                    return Err(Error::Parse {
                        origin: origin.into(),
                        line,
                        message: format!(
                            "variable '{}' is declared twice (first on line {prev})",
                            variable.name
                        ),
                    });
                }
                variables.push((variable, line));
            }
            Tok::Word("probability") => {
                p.pos += 1;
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
        while !self.is_punct(close) {
            if self.is_punct(',') {
                self.pos += 1;
                continue;
            }
            out.push(self.word_str(what)?);
        }
        Ok(out)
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
            self.pos += 1;
        }
        let parents = self.words_until(')', "a parent name")?;
        self.punct(')')?;
        self.punct('{')?;
        let mut block = ProbBlock {
            line,
            child,
            parents: parents.into_iter().map(str::to_string).collect(),
            rows: Vec::new(),
            table: None,
            default: None,
        };
        while !self.is_punct('}') {
            let row_line = self.line();
            if self.is_punct('(') {
                self.pos += 1;
                let states = self.words_until(')', "a parent state")?;
                self.punct(')')?;
                let values = self.numbers()?;
                block.rows.push((states, values, row_line));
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
        for (states, row, line) in &b.rows {
            let cfg = self.row_config(b, parents, states, *line)?;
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

    /// The parent configuration a labelled row names (last parent fastest).
    fn row_config(
        &self,
        b: &ProbBlock<'_>,
        parents: &[usize],
        states: &[&str],
        line: usize,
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
        for (&pv, s) in parents.iter().zip(states) {
            let v = &self.vars[pv];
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

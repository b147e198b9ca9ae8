//! Categorical data sets: named variables with named states, stored column-major
//! as one `u8` state index per cell so that counting a family touches only the
//! few columns it needs. Reads and writes tab- or comma-delimited text with a
//! header line.

use std::collections::{BTreeSet, HashMap};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, join_names};

/// Largest number of states a variable may have (state indices are stored as `u8`).
pub const MAX_STATES: usize = 255;

/// A discrete variable: a name and its states, in index order.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variable {
    pub name: String,
    pub states: Vec<String>,
}

impl Variable {
    /// A variable with the given name and states (in index order).
    pub fn new<N: Into<String>, S: Into<String>>(
        name: N,
        states: impl IntoIterator<Item = S>,
    ) -> Self {
        Variable {
            name: name.into(),
            states: states.into_iter().map(Into::into).collect(),
        }
    }

    /// Number of states.
    pub fn cardinality(&self) -> usize {
        self.states.len()
    }

    /// Index of a state by name.
    pub fn state_index(&self, state: &str) -> Option<usize> {
        self.states.iter().position(|s| s == state)
    }

    /// Index of a state by name, or an error listing the valid states.
    pub fn require_state(&self, state: &str, context: &str) -> Result<usize> {
        self.state_index(state).ok_or_else(|| Error::UnknownState {
            variable: self.name.clone(),
            state: state.to_string(),
            context: context.to_string(),
            valid: join_names(&self.states),
        })
    }
}

/// Checks a list of variables: non-empty unique names, 1..=255 unique states each.
pub(crate) fn validate_variables(variables: &[Variable]) -> Result<()> {
    let mut seen = BTreeSet::new();
    for v in variables {
        if v.name.is_empty() {
            return Err(Error::InvalidData("a variable has an empty name".into()));
        }
        if !seen.insert(v.name.as_str()) {
            return Err(Error::InvalidData(format!(
                "variable '{}' appears twice",
                v.name
            )));
        }
        if v.states.is_empty() || v.states.len() > MAX_STATES {
            return Err(Error::InvalidData(format!(
                "variable '{}' has {} states; between 1 and {MAX_STATES} are allowed",
                v.name,
                v.states.len()
            )));
        }
        let mut states = BTreeSet::new();
        for s in &v.states {
            if s.is_empty() {
                return Err(Error::InvalidData(format!(
                    "variable '{}' has an empty state name",
                    v.name
                )));
            }
            if !states.insert(s.as_str()) {
                return Err(Error::InvalidData(format!(
                    "variable '{}' lists state '{s}' twice",
                    v.name
                )));
            }
        }
    }
    Ok(())
}

/// Index of a variable by name in a list, or an error listing the known names.
pub(crate) fn find_variable(variables: &[Variable], name: &str, context: &str) -> Result<usize> {
    variables
        .iter()
        .position(|v| v.name == name)
        .ok_or_else(|| Error::UnknownVariable {
            name: name.to_string(),
            context: context.to_string(),
            known: join_names(
                &variables
                    .iter()
                    .map(|v| v.name.as_str())
                    .collect::<Vec<_>>(),
            ),
        })
}

/// Field separator of delimited text.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Delimiter {
    /// Tab if the header line contains a tab, else comma if it contains a comma,
    /// else tab (a single column).
    #[default]
    Auto,
    Tab,
    Comma,
}

impl Delimiter {
    fn resolve(self, header: &str) -> char {
        match self {
            Delimiter::Tab => '\t',
            Delimiter::Comma => ',',
            Delimiter::Auto => {
                if header.contains('\t') {
                    '\t'
                } else if header.contains(',') {
                    ','
                } else {
                    '\t'
                }
            }
        }
    }
}

/// How to read delimited text.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReadOptions {
    pub delimiter: Delimiter,
    /// Header names of columns to drop (for example an experiment id). Each must exist.
    pub skip_columns: Vec<String>,
    /// Declared states per variable, in index order. A column with a declaration
    /// gets exactly these states in this order (values outside it are an error);
    /// a column without one gets the values it contains, sorted by byte order.
    /// Declarations of variables that are not columns are ignored, so one
    /// declaration file can serve several data files.
    pub states: Option<Vec<Variable>>,
}

/// A categorical data set: `n_rows` observations of named variables.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "DatasetFile", into = "DatasetFile")]
pub struct Dataset {
    variables: Vec<Variable>,
    columns: Vec<Vec<u8>>,
    n_rows: usize,
}

/// Serialized form of a data set (variables plus one state-index column each).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DatasetFile {
    variables: Vec<Variable>,
    columns: Vec<Vec<u8>>,
}

impl TryFrom<DatasetFile> for Dataset {
    type Error = Error;
    fn try_from(f: DatasetFile) -> Result<Self> {
        Dataset::from_columns(f.variables, f.columns)
    }
}

impl From<Dataset> for DatasetFile {
    fn from(d: Dataset) -> Self {
        DatasetFile {
            variables: d.variables,
            columns: d.columns,
        }
    }
}

/// Splits text into (1-based line number, line without `\r`).
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

/// Parses state declarations: one variable a line, the name followed by its
/// states in index order, separated by tabs (or, if a line has no tab, by
/// whitespace). Blank lines and lines starting with `#` are skipped.
pub fn parse_state_declarations(text: &str, origin: &str) -> Result<Vec<Variable>> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out: Vec<Variable> = Vec::new();
    let mut first_line: HashMap<String, usize> = HashMap::new();
    for (line_no, line) in numbered_lines(text) {
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = if line.contains('\t') {
            line.split('\t')
                .map(str::trim)
                .filter(|f| !f.is_empty())
                .collect()
        } else {
            trimmed.split_whitespace().collect()
        };
        let err = |message: String| Error::Parse {
            origin: origin.to_string(),
            line: line_no,
            column: None,
            message,
        };
        let name = fields[0];
        let states = &fields[1..];
        if states.is_empty() {
            return Err(err(format!(
                "variable '{name}' declares no states; write the name followed by its states"
            )));
        }
        if states.len() > MAX_STATES {
            return Err(err(format!(
                "variable '{name}' declares {} states; at most {MAX_STATES} are allowed",
                states.len()
            )));
        }
        if let Some(prev) = first_line.get(name) {
            return Err(err(format!(
                "variable '{name}' is declared again (first on line {prev})"
            )));
        }
        let mut seen = BTreeSet::new();
        for s in states {
            if !seen.insert(*s) {
                return Err(err(format!("variable '{name}' lists state '{s}' twice")));
            }
        }
        first_line.insert(name.to_string(), line_no);
        out.push(Variable::new(name, states.iter().copied()));
    }
    Ok(out)
}

fn parse_error(origin: &str, line: usize, message: String) -> Error {
    Error::Parse {
        origin: origin.to_string(),
        line,
        column: None,
        message,
    }
}

/// The header of a delimited text: the column names, the columns kept (not skipped) and,
/// for each kept column, its declared variable (if any).
struct Columns<'t, 'o> {
    origin: &'o str,
    header_line: usize,
    names: Vec<&'t str>,
    kept: Vec<usize>,
    declared: Vec<Option<&'o Variable>>,
}

/// The values read so far, per kept column: state indices, and for undeclared columns the
/// index each state name was given when first seen (re-indexed in sorted order at the end).
struct ColumnValues {
    interned: Vec<HashMap<String, u32>>,
    raw: Vec<Vec<u32>>,
}

impl<'t, 'o> Columns<'t, 'o> {
    fn err(&self, line: usize, message: String) -> Error {
        parse_error(self.origin, line, message)
    }

    fn from_header(
        header: &'t [String],
        header_line: usize,
        options: &'o ReadOptions,
        origin: &'o str,
    ) -> Result<Self> {
        let err = |message: String| parse_error(origin, header_line, message);
        let names: Vec<&str> = header.iter().map(String::as_str).collect();
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (i, name) in names.iter().enumerate() {
            if name.is_empty() {
                return Err(err(format!("header column {} has an empty name", i + 1)));
            }
            if let Some(prev) = seen.insert(name, i) {
                return Err(err(format!(
                    "duplicate column '{name}' (columns {} and {})",
                    prev + 1,
                    i + 1
                )));
            }
        }
        for skip in &options.skip_columns {
            if !names.contains(&skip.as_str()) {
                return Err(Error::UnknownVariable {
                    name: skip.clone(),
                    context: format!(" in skip_columns ({origin} header, line {header_line})"),
                    known: join_names(&names),
                });
            }
        }
        let kept: Vec<usize> = (0..names.len())
            .filter(|&i| !options.skip_columns.iter().any(|s| s == names[i]))
            .collect();
        if kept.is_empty() {
            return Err(err("no columns are left after skip_columns".into()));
        }
        if let Some(decl) = &options.states {
            validate_variables(decl)?;
        }
        let declared: Vec<Option<&Variable>> = kept
            .iter()
            .map(|&i| {
                options
                    .states
                    .as_ref()
                    .and_then(|d| d.iter().find(|v| v.name == names[i]))
            })
            .collect();
        Ok(Columns {
            origin,
            header_line,
            names,
            kept,
            declared,
        })
    }

    /// One data line's fields into `values`.
    fn read_row(&self, line_no: usize, fields: &[String], values: &mut ColumnValues) -> Result<()> {
        let names = &self.names;
        if fields.len() != names.len() {
            return Err(self.err(
                line_no,
                format!(
                    "{} fields, but the header (line {}) has {} columns{}",
                    fields.len(),
                    self.header_line,
                    names.len(),
                    if fields.len() > names.len() {
                        format!("; the extra field starts at column {}", names.len() + 1)
                    } else {
                        format!(
                            "; column {} ('{}') and after are missing",
                            fields.len() + 1,
                            names[fields.len()]
                        )
                    }
                ),
            ));
        }
        for (k, &col) in self.kept.iter().enumerate() {
            let value = fields[col].as_str();
            if value.is_empty() {
                return Err(self.err(
                    line_no,
                    format!(
                        "column {} ('{}') is empty; missing values are not supported, \
                         every field needs a state name",
                        col + 1,
                        names[col]
                    ),
                ));
            }
            let index = match self.declared[k] {
                Some(var) => var.state_index(value).ok_or_else(|| {
                    self.err(
                        line_no,
                        format!(
                            "column '{}': unknown state '{value}'; declared states: {}",
                            names[col],
                            join_names(&var.states)
                        ),
                    )
                })? as u32,
                None => {
                    let map = &mut values.interned[k];
                    let next = map.len() as u32;
                    *map.entry(value.to_string()).or_insert(next)
                }
            };
            values.raw[k].push(index);
        }
        Ok(())
    }

    /// The variables and state-index columns: declared columns as read, undeclared ones
    /// with their states sorted by name.
    fn finish(&self, values: ColumnValues) -> Result<(Vec<Variable>, Vec<Vec<u8>>)> {
        let mut variables = Vec::with_capacity(self.kept.len());
        let mut columns = Vec::with_capacity(self.kept.len());
        for (k, &col) in self.kept.iter().enumerate() {
            let raw = &values.raw[k];
            if let Some(var) = self.declared[k] {
                variables.push(var.clone());
                columns.push(raw.iter().map(|&s| s as u8).collect());
                continue;
            }
            let mut states: Vec<(&String, u32)> =
                values.interned[k].iter().map(|(s, &i)| (s, i)).collect();
            states.sort();
            if states.len() > MAX_STATES {
                return Err(self.err(
                    self.header_line,
                    format!(
                        "column {} ('{}') has {} distinct values; at most {MAX_STATES} are allowed",
                        col + 1,
                        self.names[col],
                        states.len()
                    ),
                ));
            }
            let mut remap = vec![0u8; states.len()];
            for (new, (_, old)) in states.iter().enumerate() {
                remap[*old as usize] = new as u8;
            }
            variables.push(Variable::new(
                self.names[col],
                states.iter().map(|(s, _)| s.as_str()),
            ));
            columns.push(raw.iter().map(|&s| remap[s as usize]).collect());
        }
        Ok((variables, columns))
    }
}

impl Dataset {
    /// Builds a data set from variables and one column of state indices each.
    pub fn from_columns(variables: Vec<Variable>, columns: Vec<Vec<u8>>) -> Result<Self> {
        validate_variables(&variables)?;
        if columns.len() != variables.len() {
            return Err(Error::InvalidData(format!(
                "{} variables but {} columns",
                variables.len(),
                columns.len()
            )));
        }
        let n_rows = columns.first().map_or(0, Vec::len);
        for (v, col) in variables.iter().zip(&columns) {
            if col.len() != n_rows {
                return Err(Error::InvalidData(format!(
                    "column '{}' has {} rows, the first column has {n_rows}",
                    v.name,
                    col.len()
                )));
            }
            if let Some(row) = col.iter().position(|&s| s as usize >= v.cardinality()) {
                return Err(Error::InvalidData(format!(
                    "column '{}', row {row}: state index {} but the variable has {} states",
                    v.name,
                    col[row],
                    v.cardinality()
                )));
            }
        }
        Ok(Dataset {
            variables,
            columns,
            n_rows,
        })
    }

    /// A data set with the given variables and no rows.
    pub fn empty(variables: Vec<Variable>) -> Result<Self> {
        let columns = vec![Vec::new(); variables.len()];
        Dataset::from_columns(variables, columns)
    }

    /// Builds a data set from rows of state indices (`rows[r][v]`).
    pub fn from_rows(variables: Vec<Variable>, rows: &[Vec<usize>]) -> Result<Self> {
        let mut columns = vec![Vec::with_capacity(rows.len()); variables.len()];
        for (r, row) in rows.iter().enumerate() {
            if row.len() != variables.len() {
                return Err(Error::InvalidData(format!(
                    "row {r} has {} values, there are {} variables",
                    row.len(),
                    variables.len()
                )));
            }
            for (v, &s) in row.iter().enumerate() {
                if s >= variables[v].cardinality() {
                    return Err(Error::InvalidData(format!(
                        "row {r}, variable '{}': state index {s} but the variable has {} states",
                        variables[v].name,
                        variables[v].cardinality()
                    )));
                }
                columns[v].push(s as u8);
            }
        }
        Dataset::from_columns(variables, columns)
    }

    /// Reads delimited text with a header line (split by the `tabular` crate: quoted
    /// fields may hold the delimiter, CRLF line ends and a byte-order mark are read).
    /// Errors name the line (1-based, counting the header as line 1) and the column.
    /// Blank lines are skipped; fields are trimmed.
    pub fn from_delimited(text: &str, options: &ReadOptions) -> Result<Self> {
        Self::parse_delimited(text, options, "data")
    }

    /// Reads a delimited file; errors name the file.
    pub fn from_path(path: impl AsRef<Path>, options: &ReadOptions) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse_delimited(&text, options, &path.display().to_string())
    }

    fn parse_delimited(text: &str, options: &ReadOptions, origin: &str) -> Result<Self> {
        // A byte-order mark (spreadsheets write one) is not part of the first name.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let first = numbered_lines(text).find(|(_, l)| !l.trim().is_empty());
        let delim = options.delimiter.resolve(first.map_or("", |(_, l)| l));
        let records =
            tabular::records(text, &tabular::Options::data(delim as u8)).map_err(|e| {
                parse_error(
                    origin,
                    e.line as usize,
                    format!("character {}: {}", e.column, e.message),
                )
            })?;
        let mut records = records.into_iter();
        let Some(header) = records.next() else {
            return Err(parse_error(
                origin,
                1,
                "the input is empty; expected a header line naming the columns".into(),
            ));
        };
        let header_line = header.line as usize;
        let cols = Columns::from_header(&header.fields, header_line, options, origin)?;
        let mut values = ColumnValues {
            interned: vec![HashMap::new(); cols.kept.len()],
            raw: vec![Vec::new(); cols.kept.len()],
        };
        for record in records {
            cols.read_row(record.line as usize, &record.fields, &mut values)?;
        }
        let (variables, columns) = cols.finish(values)?;
        // A column with no rows and no declaration has no states: say so clearly.
        if let Some(v) = variables.iter().find(|v| v.states.is_empty()) {
            return Err(cols.err(
                header_line,
                format!(
                    "column '{}' has no values and no declared states, so its states are unknown",
                    v.name
                ),
            ));
        }
        Dataset::from_columns(variables, columns)
    }

    /// Writes the data as delimited text with a header (`Auto` means tab), one
    /// row a line, each line ending in `\n`.
    pub fn to_delimited(&self, delimiter: Delimiter) -> String {
        let d = match delimiter {
            Delimiter::Comma => ',',
            Delimiter::Tab | Delimiter::Auto => '\t',
        };
        let mut out = String::new();
        for (i, v) in self.variables.iter().enumerate() {
            if i > 0 {
                out.push(d);
            }
            out.push_str(&v.name);
        }
        out.push('\n');
        for r in 0..self.n_rows {
            for (i, v) in self.variables.iter().enumerate() {
                if i > 0 {
                    out.push(d);
                }
                out.push_str(&v.states[self.columns[i][r] as usize]);
            }
            out.push('\n');
        }
        out
    }

    /// Appends the rows of `other`, matching variables and states by name (the
    /// column order of `other` may differ). Fails, changing nothing, if the
    /// variable sets differ or `other` uses a state `self` does not have.
    pub fn append(&mut self, other: &Dataset) -> Result<()> {
        let mapping = self.mapping_from(other, "appended data")?;
        for (v, (col, remap)) in mapping.iter().enumerate() {
            let src = &other.columns[*col];
            self.columns[v].extend(src.iter().map(|&s| remap[s as usize]));
        }
        self.n_rows += other.n_rows;
        Ok(())
    }

    /// For each variable of `self`: the matching column of `other` and a state
    /// remapping from `other`'s indices to `self`'s.
    pub(crate) fn mapping_from(
        &self,
        other: &Dataset,
        what: &str,
    ) -> Result<Vec<(usize, Vec<u8>)>> {
        if let Some(extra) = other
            .variables
            .iter()
            .find(|o| !self.variables.iter().any(|v| v.name == o.name))
        {
            return Err(Error::InvalidData(format!(
                "{what} has variable '{}' which is not one of: {}",
                extra.name,
                join_names(&self.variable_names())
            )));
        }
        let mut mapping = Vec::with_capacity(self.variables.len());
        for v in &self.variables {
            let col = find_variable(
                &other.variables,
                &v.name,
                &format!(" (missing from {what})"),
            )?;
            let used = other.state_counts(col);
            let mut remap = vec![0u8; other.variables[col].cardinality()];
            for (s, name) in other.variables[col].states.iter().enumerate() {
                match v.state_index(name) {
                    Some(i) => remap[s] = i as u8,
                    // A state that is declared but never observed does no harm.
                    None if used[s] == 0 => {}
                    None => {
                        return Err(Error::UnknownState {
                            variable: v.name.clone(),
                            state: name.clone(),
                            context: format!(" in {what}"),
                            valid: join_names(&v.states),
                        });
                    }
                }
            }
            mapping.push((col, remap));
        }
        Ok(mapping)
    }

    /// The variables, in column order.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// Variable names, in column order.
    pub fn variable_names(&self) -> Vec<&str> {
        self.variables.iter().map(|v| v.name.as_str()).collect()
    }

    /// Number of variables (columns).
    pub fn n_vars(&self) -> usize {
        self.variables.len()
    }

    /// Number of observations (rows).
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Number of states of each variable.
    pub fn cardinalities(&self) -> Vec<usize> {
        self.variables.iter().map(Variable::cardinality).collect()
    }

    /// Column of state indices of variable `v`.
    pub fn column(&self, v: usize) -> &[u8] {
        &self.columns[v]
    }

    /// State index of variable `v` in row `r`.
    pub fn value(&self, r: usize, v: usize) -> usize {
        self.columns[v][r] as usize
    }

    /// Index of a variable by name, or an error listing the known names.
    pub fn var_index(&self, name: &str) -> Result<usize> {
        find_variable(&self.variables, name, "")
    }

    /// How often each state of variable `v` occurs.
    pub fn state_counts(&self, v: usize) -> Vec<usize> {
        let mut counts = vec![0; self.variables[v].cardinality()];
        for &s in &self.columns[v] {
            counts[s as usize] += 1;
        }
        counts
    }

    /// A data set with the given rows (in the given order; repeats allowed).
    pub fn select_rows(&self, rows: &[usize]) -> Result<Dataset> {
        if let Some(&bad) = rows.iter().find(|&&r| r >= self.n_rows) {
            return Err(Error::IndexOutOfRange {
                what: "row",
                index: bad,
                len: self.n_rows,
            });
        }
        let columns = self
            .columns
            .iter()
            .map(|c| rows.iter().map(|&r| c[r]).collect())
            .collect();
        Ok(Dataset {
            variables: self.variables.clone(),
            columns,
            n_rows: rows.len(),
        })
    }

    /// A data set with only the named variables, in the given order.
    pub fn select_variables(&self, names: &[&str]) -> Result<Dataset> {
        let mut variables = Vec::with_capacity(names.len());
        let mut columns = Vec::with_capacity(names.len());
        for name in names {
            let v = self.var_index(name)?;
            variables.push(self.variables[v].clone());
            columns.push(self.columns[v].clone());
        }
        Dataset::from_columns(variables, columns)
    }
}

//! Demonstrations that users write themselves, as YAML or CSV (state, action, optional
//! effects and next state), parsed into [`Demonstrations`] with line-numbered errors.
//! `archive/README.md` documents both forms with examples.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_saphyr::Spanned;

use crate::demonstrations::{DemoStep, Demonstrations, PerceivedEffects, Transition};
use crate::error::ArchiveError;
use crate::scan::MAGIC;

fn text_error(source: &str, line: u64, column: Option<u64>, message: String) -> ArchiveError {
    ArchiveError::DemoText {
        source_name: source.to_string(),
        line,
        column,
        message,
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct YamlFile {
    #[serde(default)]
    info: BTreeMap<String, String>,
    steps: Vec<YamlStep>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct YamlStep {
    state: Spanned<String>,
    action: Spanned<String>,
    #[serde(default)]
    episode: u32,
    #[serde(default)]
    step: Option<u32>,
    #[serde(default)]
    effects: Option<YamlEffects>,
    #[serde(default)]
    next_state: Option<String>,
    #[serde(default)]
    outcome: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct YamlEffects {
    #[serde(default)]
    object: BTreeMap<String, String>,
    #[serde(default)]
    continuous: BTreeMap<String, Spanned<f64>>,
    #[serde(default)]
    discrete: BTreeMap<String, String>,
}

/// Assigns `step` numbers that the user left out: the position within the episode so far.
struct StepCounter(BTreeMap<u32, u32>);

impl StepCounter {
    fn next(&mut self, episode: u32, given: Option<u32>) -> u32 {
        let n = self.0.entry(episode).or_insert(0);
        let s = given.unwrap_or(*n);
        *n = s.saturating_add(1);
        s
    }
}

/// Parses the YAML form. `source_name` (usually the file name) prefixes every error.
pub fn parse_demonstrations_yaml(
    text: &str,
    source_name: &str,
) -> Result<Demonstrations, ArchiveError> {
    let file: YamlFile = serde_saphyr::from_str(text).map_err(|e| {
        let (line, column) = e
            .location()
            .map(|l| (l.line(), Some(l.column())))
            .unwrap_or((1, None));
        text_error(source_name, line, column, yaml_message(&e))
    })?;
    let mut counter = StepCounter(BTreeMap::new());
    let mut steps = Vec::with_capacity(file.steps.len());
    for s in file.steps {
        for (field, v) in [("state", &s.state), ("action", &s.action)] {
            if v.value.trim().is_empty() {
                return Err(text_error(
                    source_name,
                    v.referenced.line(),
                    Some(v.referenced.column()),
                    format!("'{field}' must not be empty"),
                ));
            }
        }
        let effects = match s.effects {
            None => None,
            Some(e) => {
                let mut continuous = BTreeMap::new();
                for (k, v) in e.continuous {
                    if !v.value.is_finite() {
                        return Err(text_error(
                            source_name,
                            v.referenced.line(),
                            Some(v.referenced.column()),
                            format!("continuous effect '{k}' must be a finite number"),
                        ));
                    }
                    continuous.insert(k, v.value);
                }
                Some(PerceivedEffects {
                    object: e.object,
                    continuous,
                    discrete: e.discrete,
                })
            }
        };
        let transition = match (s.next_state, s.outcome) {
            (Some(next_state), outcome) => Some(Transition {
                next_state,
                outcome: outcome.map(|o| o.value),
            }),
            (None, Some(o)) => {
                return Err(text_error(
                    source_name,
                    o.referenced.line(),
                    Some(o.referenced.column()),
                    "'outcome' needs 'next_state' in the same step".into(),
                ));
            }
            (None, None) => None,
        };
        let step = counter.next(s.episode, s.step);
        steps.push(DemoStep {
            episode: s.episode,
            step,
            state: s.state.value,
            action: s.action.value,
            effects,
            recognition: None,
            transition,
        });
    }
    Ok(Demonstrations {
        info: file.info,
        steps,
    })
}

enum Column {
    Episode,
    Step,
    State,
    Action,
    NextState,
    Outcome,
    Object(String),
    Continuous(String),
    Discrete(String),
}

const CSV_COLUMNS: &str = "episode, step, state, action, next_state, outcome, object.<feature>, \
                           continuous.<effect>, discrete.<effect>";

/// Parses the CSV form. `source_name` (usually the file name) prefixes every error.
pub fn parse_demonstrations_csv(
    text: &str,
    source_name: &str,
) -> Result<Demonstrations, ArchiveError> {
    let mut columns: Option<Vec<Column>> = None;
    let mut header_line = 0;
    let mut counter = StepCounter(BTreeMap::new());
    let mut steps = Vec::new();
    let options = tabular::Options {
        comments: true,
        ..tabular::Options::data(b',')
    };
    let records = tabular::records(text, &options)
        .map_err(|e| text_error(source_name, e.line, Some(e.column), e.message))?;
    for record in records {
        let at = CsvLine {
            source: source_name,
            line_no: record.line as usize,
        };
        let fields = record.fields;
        let Some(cols) = &columns else {
            columns = Some(at.header(&fields)?);
            header_line = at.line_no;
            continue;
        };
        if fields.len() != cols.len() {
            return Err(at.err(format!(
                "{} fields, but the header (line {header_line}) has {} columns",
                fields.len(),
                cols.len()
            )));
        }
        steps.push(at.row(cols, &fields, &mut counter)?);
    }
    if columns.is_none() {
        return Err(text_error(
            source_name,
            1,
            None,
            format!("no header line; the first non-comment line names the columns ({CSV_COLUMNS})"),
        ));
    }
    Ok(Demonstrations {
        info: BTreeMap::new(),
        steps,
    })
}

/// One line of a CSV file, for its errors.
struct CsvLine<'a> {
    source: &'a str,
    line_no: usize,
}

impl CsvLine<'_> {
    fn err(&self, message: String) -> ArchiveError {
        text_error(self.source, self.line_no as u64, None, message)
    }

    /// The header line: the columns, each once, `state` and `action` among them.
    fn header(&self, fields: &[String]) -> Result<Vec<Column>, ArchiveError> {
        let mut cols = Vec::new();
        let mut seen = std::collections::BTreeSet::new();
        for name in fields {
            let name = name.trim();
            if !seen.insert(name.to_string()) {
                return Err(self.err(format!("column '{name}' appears twice")));
            }
            cols.push(self.column(name)?);
        }
        for required in ["state", "action"] {
            if !seen.contains(required) {
                return Err(self.err(format!("the header lacks the required column '{required}'")));
            }
        }
        if seen.contains("outcome") && !seen.contains("next_state") {
            return Err(self.err("column 'outcome' needs a 'next_state' column".into()));
        }
        Ok(cols)
    }

    fn column(&self, name: &str) -> Result<Column, ArchiveError> {
        Ok(match name {
            "episode" => Column::Episode,
            "step" => Column::Step,
            "state" => Column::State,
            "action" => Column::Action,
            "next_state" => Column::NextState,
            "outcome" => Column::Outcome,
            _ => match name.split_once('.') {
                Some(("object", f)) if !f.is_empty() => Column::Object(f.to_string()),
                Some(("continuous", f)) if !f.is_empty() => Column::Continuous(f.to_string()),
                Some(("discrete", f)) if !f.is_empty() => Column::Discrete(f.to_string()),
                _ => {
                    return Err(self.err(format!(
                        "unknown column '{name}'; valid columns: {CSV_COLUMNS}"
                    )));
                }
            },
        })
    }

    /// A data line with one field per column; `counter` numbers steps left out.
    fn row(
        &self,
        cols: &[Column],
        fields: &[String],
        counter: &mut StepCounter,
    ) -> Result<DemoStep, ArchiveError> {
        let mut row = CsvRow::default();
        for (c, v) in cols.iter().zip(fields) {
            self.cell(&mut row, c, v.trim())?;
        }
        for (name, v) in [("state", &row.state), ("action", &row.action)] {
            if v.is_empty() {
                return Err(self.err(format!("column '{name}' must not be empty")));
            }
        }
        if row.outcome.is_some() && row.next_state.is_none() {
            return Err(self.err("column 'outcome' is set but 'next_state' is empty".into()));
        }
        let step = counter.next(row.episode, row.step);
        Ok(DemoStep {
            episode: row.episode,
            step,
            state: row.state,
            action: row.action,
            effects: row.has_effects.then_some(row.effects),
            recognition: None,
            transition: row.next_state.map(|next_state| Transition {
                next_state,
                outcome: row.outcome,
            }),
        })
    }

    /// One (trimmed) field `v` of column `c` into `row`; empty optional fields are left out.
    fn cell(&self, row: &mut CsvRow, c: &Column, v: &str) -> Result<(), ArchiveError> {
        let parse_u32 = |name: &str| -> Result<u32, ArchiveError> {
            v.parse::<u32>().map_err(|_| {
                self.err(format!(
                    "column '{name}': '{v}' is not a whole number from 0 to {}",
                    u32::MAX
                ))
            })
        };
        match c {
            Column::Episode if !v.is_empty() => row.episode = parse_u32("episode")?,
            Column::Step if !v.is_empty() => row.step = Some(parse_u32("step")?),
            Column::State => row.state = v.to_string(),
            Column::Action => row.action = v.to_string(),
            Column::NextState if !v.is_empty() => row.next_state = Some(v.to_string()),
            Column::Outcome if !v.is_empty() => row.outcome = Some(v.to_string()),
            Column::Object(f) if !v.is_empty() => {
                row.effects.object.insert(f.clone(), v.to_string());
                row.has_effects = true;
            }
            Column::Discrete(f) if !v.is_empty() => {
                row.effects.discrete.insert(f.clone(), v.to_string());
                row.has_effects = true;
            }
            Column::Continuous(f) if !v.is_empty() => {
                let x: f64 = v
                    .parse()
                    .ok()
                    .filter(|x: &f64| x.is_finite())
                    .ok_or_else(|| {
                        self.err(format!(
                            "column 'continuous.{f}': '{v}' is not a finite number"
                        ))
                    })?;
                row.effects.continuous.insert(f.clone(), x);
                row.has_effects = true;
            }
            _ => {}
        }
        Ok(())
    }
}

/// The values of one data line, as its fields are read.
#[derive(Default)]
struct CsvRow {
    episode: u32,
    step: Option<u32>,
    state: String,
    action: String,
    next_state: Option<String>,
    outcome: Option<String>,
    effects: PerceivedEffects,
    has_effects: bool,
}

/// Reads demonstrations in any of the three forms: MCAP (by its magic bytes), CSV (by a
/// `.csv` file name) or YAML (anything else).
pub fn load_demonstrations(
    bytes: &[u8],
    source_name: &str,
) -> Result<Demonstrations, ArchiveError> {
    if bytes.starts_with(MAGIC) {
        return crate::demonstrations::read_demonstrations(bytes);
    }
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let upto = &bytes[..e.valid_up_to()];
        let line = upto.iter().filter(|b| **b == b'\n').count() as u64 + 1;
        text_error(
            source_name,
            line,
            None,
            "the file is not UTF-8 text (nor an MCAP file)".into(),
        )
    })?;
    if source_name.to_ascii_lowercase().ends_with(".csv") {
        parse_demonstrations_csv(text, source_name)
    } else {
        parse_demonstrations_yaml(text, source_name)
    }
}

/// The YAML error's message without the location (which our own prefix carries) and without
/// the source snippet.
fn yaml_message(e: &serde_saphyr::Error) -> String {
    let text = e.without_snippet().to_string();
    let text = text.strip_prefix("error: ").unwrap_or(&text);
    // Drop a trailing " at line N, column M" that repeats our prefix.
    if let Some(i) = text.rfind(" at line ") {
        let loc = &text[i + " at line ".len()..];
        let is_location = loc
            .split(", column ")
            .all(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
        if is_location {
            return text[..i].to_string();
        }
    }
    text.to_string()
}

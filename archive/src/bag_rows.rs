//! A ROS 2 bag as a table: the columns a user declares (each a topic and a dotted field path
//! into its messages, e.g. `/demo/effects` and `twist.linear.x`), one row per message index.
//! Row `k` holds field `f` of the `k`-th message (in [`crate::read_bag`]'s order: log time,
//! topic, sequence) of every declared topic, so every topic the columns name must hold the
//! same number of messages. This is how `import_demonstrations` and `import_trials` read a
//! bag: the stage says which column is the state, the action, an effect or a feature, and
//! converts the cells with [`BagCell::text`] and [`BagCell::number`], whose errors name the
//! topic, the field and the message index.

use std::collections::BTreeMap;

use crate::bag::{BagFile, read_bag};
use crate::error::ArchiveError;
use crate::ros2::Value;

/// One declared column: a topic and a dotted path into its messages (`data`,
/// `twist.linear.x`, `poses.0.position.x`; empty for the whole message).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BagColumn<'a> {
    pub topic: &'a str,
    pub field: &'a str,
}

/// One cell of the table: the value of one column's field in one message.
#[derive(Debug, Clone, PartialEq)]
pub struct BagCell {
    pub topic: String,
    pub field: String,
    /// The message's position among its topic's messages (from 0), which is the row.
    pub index: usize,
    pub log_time: u64,
    pub value: Value,
}

impl BagCell {
    /// An error about this cell: `message K on 'TOPIC' (log time T), field 'F': REASON`.
    pub fn error(&self, reason: String) -> ArchiveError {
        ArchiveError::Bag {
            place: format!(
                "message {} on '{}' (log time {}), field '{}'",
                self.index, self.topic, self.log_time, self.field
            ),
            reason,
        }
    }

    /// The cell as text: a `string` field (e.g. `std_msgs/msg/String`'s `data`).
    pub fn text(&self) -> Result<String, ArchiveError> {
        match &self.value {
            Value::String(s) => Ok(s.clone()),
            v => Err(self.error(format!("a string was expected, found {}", v.kind()))),
        }
    }

    /// The cell as a number: any integer or floating-point field.
    pub fn number(&self) -> Result<f64, ArchiveError> {
        self.value.as_f64().ok_or_else(|| {
            self.error(format!(
                "a number was expected, found {}",
                self.value.kind()
            ))
        })
    }
}

/// The bag's rows for `columns`: `rows[k][c]` is column `c` of message `k`. A topic that is
/// not in the bag, a field that a message lacks, or topics with different message counts are
/// errors naming the topic (and the field and message).
pub fn read_bag_rows(
    files: &[BagFile<'_>],
    columns: &[BagColumn<'_>],
) -> Result<Vec<Vec<BagCell>>, ArchiveError> {
    let mut topics: Vec<&str> = columns.iter().map(|c| c.topic).collect();
    topics.sort_unstable();
    topics.dedup();
    let messages = read_bag(files, &topics)?;
    let mut by_topic: BTreeMap<&str, Vec<&crate::bag::BagMessage>> = BTreeMap::new();
    for m in &messages {
        by_topic.entry(m.topic.as_str()).or_default().push(m);
    }
    let counts: Vec<(&str, usize)> = topics
        .iter()
        .map(|t| (*t, by_topic.get(t).map_or(0, Vec::len)))
        .collect();
    let rows = counts.first().map_or(0, |(_, n)| *n);
    if counts.iter().any(|(_, n)| *n != rows) {
        let listed: Vec<String> = counts.iter().map(|(t, n)| format!("'{t}' {n}")).collect();
        return Err(ArchiveError::Bag {
            place: "the mapped topics".to_string(),
            reason: format!(
                "message k of one topic is read with message k of the others, so they must hold \
                 as many messages each, but they hold {}",
                listed.join(", ")
            ),
        });
    }
    (0..rows)
        .map(|k| {
            columns
                .iter()
                .map(|c| cell(by_topic[c.topic][k], c.field))
                .collect()
        })
        .collect()
}

fn cell(m: &crate::bag::BagMessage, field: &str) -> Result<BagCell, ArchiveError> {
    let mut out = BagCell {
        topic: m.topic.clone(),
        field: field.to_string(),
        index: m.index,
        log_time: m.log_time,
        value: Value::Bool(false),
    };
    match m.value.at_path(field) {
        Some(v) => {
            out.value = v.clone();
            Ok(out)
        }
        None => Err(out.error(format!(
            "{} has no such field ({})",
            m.type_name,
            field_names(&m.value).join(", ")
        ))),
    }
}

/// The field paths of a message, to say what a wrong path could have been.
fn field_names(v: &Value) -> Vec<String> {
    fn walk(v: &Value, prefix: &str, out: &mut Vec<String>) {
        match v {
            Value::Message(fields) => {
                for (name, f) in fields {
                    let path = if prefix.is_empty() {
                        name.clone()
                    } else {
                        format!("{prefix}.{name}")
                    };
                    walk(f, &path, out);
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    let mut out = Vec::new();
    walk(v, "", &mut out);
    out
}

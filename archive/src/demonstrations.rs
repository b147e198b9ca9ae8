//! Recorded demonstrations as MCAP (format `pipeline-demonstrations`, version 1).
//!
//! One demonstration step is spread over up to five JSON-schema channels that share the step's
//! index as log time, so that a viewer can plot each aspect on its own:
//! `/demo/state` (episode, step, state), `/demo/true_action` (what the demonstrator really
//! did), `/demo/effects` (object features, continuous and discretized perceived effects),
//! `/demo/recognition` (the action the robot recognised and its posterior) and
//! `/demo/transition` (the world's state transition). State and true action are required for
//! every step; the others are optional (a user's own recordings may have only state and
//! action). The Metadata record `pipeline.demonstrations` holds free-form information
//! (task, demonstrator, seed, ...).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{ArchiveError, RecordKind};
use crate::format::{
    DEMONSTRATIONS_FORMAT, FORMAT_METADATA, check_format, decode_json, expect_channels,
    format_marker, require_our_layout, single_metadata,
};
use crate::jsonnum::{NUM_SCHEMA, Num};
use crate::scan::{MessageRec, scan};
use crate::writer::JsonMcapWriter;

pub const STATE_TOPIC: &str = "/demo/state";
pub const TRUE_ACTION_TOPIC: &str = "/demo/true_action";
pub const EFFECTS_TOPIC: &str = "/demo/effects";
pub const RECOGNITION_TOPIC: &str = "/demo/recognition";
pub const TRANSITION_TOPIC: &str = "/demo/transition";
/// Metadata record with the set's free-form information.
pub const INFO_METADATA: &str = "pipeline.demonstrations";

const CHANNELS: [(&str, &str); 5] = [
    (STATE_TOPIC, "pipeline.demo.State"),
    (TRUE_ACTION_TOPIC, "pipeline.demo.TrueAction"),
    (EFFECTS_TOPIC, "pipeline.demo.Effects"),
    (RECOGNITION_TOPIC, "pipeline.demo.Recognition"),
    (TRANSITION_TOPIC, "pipeline.demo.Transition"),
];

const HEAD: &str = r#""$schema":"https://json-schema.org/draft/2020-12/schema","type":"object","additionalProperties":false"#;

fn schemas() -> [String; 5] {
    let index = r#""index":{"type":"integer","minimum":0,"description":"step number in the file; equals the log time"}"#;
    [
        format!(
            r#"{{{HEAD},"title":"pipeline.demo.State","description":"The world state before the step","properties":{{{index},"episode":{{"type":"integer","minimum":0}},"step":{{"type":"integer","minimum":0}},"state":{{"type":"string"}}}},"required":["index","episode","step","state"]}}"#
        ),
        format!(
            r#"{{{HEAD},"title":"pipeline.demo.TrueAction","description":"The action the demonstrator really performed","properties":{{{index},"action":{{"type":"string"}}}},"required":["index","action"]}}"#
        ),
        format!(
            r#"{{{HEAD},"title":"pipeline.demo.Effects","description":"What the robot perceived: object features, continuous effects, and the same effects discretized with the robot's own clusters","properties":{{{index},"object":{{"type":"object","additionalProperties":{{"type":"string"}}}},"continuous":{{"type":"object","additionalProperties":{NUM_SCHEMA}}},"discrete":{{"type":"object","additionalProperties":{{"type":"string"}}}}}},"required":["index","object","continuous","discrete"]}}"#
        ),
        format!(
            r#"{{{HEAD},"title":"pipeline.demo.Recognition","description":"The action the robot recognised and its posterior over actions","properties":{{{index},"action":{{"type":"string"}},"posterior":{{"type":"array","items":{{"type":"object","additionalProperties":false,"properties":{{"action":{{"type":"string"}},"probability":{NUM_SCHEMA}}},"required":["action","probability"]}}}}}},"required":["index","action","posterior"]}}"#
        ),
        format!(
            r#"{{{HEAD},"title":"pipeline.demo.Transition","description":"The world's state transition caused by the step","properties":{{{index},"state":{{"type":"string"}},"action":{{"type":"string"}},"next_state":{{"type":"string"}},"outcome":{{"type":["string","null"]}}}},"required":["index","state","action","next_state","outcome"]}}"#
        ),
    ]
}

/// A set of demonstration steps with free-form information about it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Demonstrations {
    /// Task, demonstrator, seed, source, ... (written as a sorted Metadata record).
    pub info: BTreeMap<String, String>,
    /// The steps, in order.
    pub steps: Vec<DemoStep>,
}

/// One demonstration step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DemoStep {
    /// Which demonstration (trajectory) the step belongs to.
    pub episode: u32,
    /// Position within its episode.
    pub step: u32,
    /// The world state before the step, by name (e.g. `(Box, ball)`).
    pub state: String,
    /// The action the demonstrator really performed.
    pub action: String,
    /// What the robot perceived, if recorded.
    pub effects: Option<PerceivedEffects>,
    /// What the robot recognised, if recorded.
    pub recognition: Option<Recognition>,
    /// The world's state transition, if recorded.
    pub transition: Option<Transition>,
}

/// Perceived effects of one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PerceivedEffects {
    /// Object features the robot saw (e.g. Shape, Size, Color).
    pub object: BTreeMap<String, String>,
    /// Continuous perceptions (e.g. ObjVel in m/s).
    pub continuous: BTreeMap<String, f64>,
    /// The same perceptions discretized with the robot's clusters (e.g. ObjVel = fast).
    pub discrete: BTreeMap<String, String>,
}

/// The recognised action and the posterior over all actions, in the recogniser's order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recognition {
    pub action: String,
    pub posterior: Vec<(String, f64)>,
}

/// The world's state transition.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Transition {
    pub next_state: String,
    /// Per-slot outcome label, e.g. removed / same / invalid.
    pub outcome: Option<String>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateWire {
    index: u64,
    episode: u32,
    step: u32,
    state: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionWire {
    index: u64,
    action: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EffectsWire {
    index: u64,
    object: BTreeMap<String, String>,
    continuous: BTreeMap<String, Num>,
    discrete: BTreeMap<String, String>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PosteriorEntry {
    action: String,
    probability: Num,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecognitionWire {
    index: u64,
    action: String,
    posterior: Vec<PosteriorEntry>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TransitionWire {
    index: u64,
    state: String,
    action: String,
    next_state: String,
    outcome: Option<String>,
}

/// Writes a demonstrations file. Identical input gives identical bytes.
pub fn write_demonstrations(d: &Demonstrations) -> Result<Vec<u8>, ArchiveError> {
    if d.steps.len() as u64 > u64::from(u32::MAX) {
        return Err(ArchiveError::InvalidInput {
            what: "demonstrations".into(),
            reason: format!("more than {} steps", u32::MAX),
        });
    }
    let mut w = JsonMcapWriter::new()?;
    let sc = schemas();
    let mut ids = [0u16; 5];
    for (i, (topic, name)) in CHANNELS.iter().enumerate() {
        ids[i] = w.add_channel(topic, name, &sc[i])?;
    }
    let mut seq = [0u64; 5];
    let mut put = |w: &mut JsonMcapWriter, c: usize, t: u64, v: &dyn erased::Json| {
        let r = v.write(w, ids[c], seq[c], t);
        seq[c] += 1;
        r
    };
    for (i, s) in d.steps.iter().enumerate() {
        let index = i as u64;
        put(
            &mut w,
            0,
            index,
            &StateWire {
                index,
                episode: s.episode,
                step: s.step,
                state: s.state.clone(),
            },
        )?;
        put(
            &mut w,
            1,
            index,
            &ActionWire {
                index,
                action: s.action.clone(),
            },
        )?;
        if let Some(e) = &s.effects {
            put(
                &mut w,
                2,
                index,
                &EffectsWire {
                    index,
                    object: e.object.clone(),
                    continuous: e
                        .continuous
                        .iter()
                        .map(|(k, v)| (k.clone(), Num(*v)))
                        .collect(),
                    discrete: e.discrete.clone(),
                },
            )?;
        }
        if let Some(r) = &s.recognition {
            put(
                &mut w,
                3,
                index,
                &RecognitionWire {
                    index,
                    action: r.action.clone(),
                    posterior: r
                        .posterior
                        .iter()
                        .map(|(a, p)| PosteriorEntry {
                            action: a.clone(),
                            probability: Num(*p),
                        })
                        .collect(),
                },
            )?;
        }
        if let Some(t) = &s.transition {
            put(
                &mut w,
                4,
                index,
                &TransitionWire {
                    index,
                    state: s.state.clone(),
                    action: s.action.clone(),
                    next_state: t.next_state.clone(),
                    outcome: t.outcome.clone(),
                },
            )?;
        }
    }
    w.metadata(FORMAT_METADATA, format_marker(DEMONSTRATIONS_FORMAT))?;
    w.metadata(INFO_METADATA, d.info.clone())?;
    w.finish()
}

/// Object-safe serialisation, so that one closure can write any wire type.
mod erased {
    use super::{ArchiveError, JsonMcapWriter};
    pub trait Json {
        fn write(
            &self,
            w: &mut JsonMcapWriter,
            ch: u16,
            seq: u64,
            t: u64,
        ) -> Result<(), ArchiveError>;
    }
    impl<T: serde::Serialize> Json for T {
        fn write(
            &self,
            w: &mut JsonMcapWriter,
            ch: u16,
            seq: u64,
            t: u64,
        ) -> Result<(), ArchiveError> {
            w.write_json(ch, seq, t, self)
        }
    }
}

fn bad(m: &MessageRec<'_>, topic: &str, reason: String) -> ArchiveError {
    ArchiveError::Content {
        what: format!("message on '{topic}'"),
        record: RecordKind::MESSAGE,
        offset: m.offset,
        reason,
    }
}

/// Reads a demonstrations file written by [`write_demonstrations`].
pub fn read_demonstrations(bytes: &[u8]) -> Result<Demonstrations, ArchiveError> {
    let s = scan(bytes)?;
    check_format(&s, DEMONSTRATIONS_FORMAT, "demonstrations file")?;
    require_our_layout(&s)?;
    let topics = expect_channels(&s, &CHANNELS, "demonstrations file")?;
    let info = single_metadata(&s, INFO_METADATA)?.metadata.clone();
    let mut reader = StepReader::default();
    for m in &s.messages {
        let Some(&pos) = topics.get(&m.channel_id) else {
            continue; // unreachable: scan() checked every message's channel exists
        };
        reader.read(m, pos)?;
    }
    let steps = reader.finish(s.footer_offset)?;
    Ok(Demonstrations { info, steps })
}

/// The steps read so far, by index; a step is opened by its state message.
#[derive(Default)]
struct StepReader {
    steps: Vec<DemoStep>,
    has_action: Vec<bool>,
    /// Per step with a transition: its (state, action) as the transition message gives
    /// them, with that message's offset and topic, checked once the step is complete.
    transition_check: Vec<Option<(String, String, u64, String)>>,
}

impl StepReader {
    /// Every message's index must equal its log time; non-state messages (`pos` > 0) must
    /// refer to a step already opened by its state message.
    fn check_index(
        &self,
        m: &MessageRec<'_>,
        topic: &str,
        pos: usize,
        index: u64,
    ) -> Result<usize, ArchiveError> {
        if index != m.log_time {
            return Err(bad(
                m,
                topic,
                format!("index {index} differs from the log time {}", m.log_time),
            ));
        }
        if pos == 0 {
            if index != self.steps.len() as u64 {
                return Err(bad(
                    m,
                    topic,
                    format!(
                        "state of step {index} where step {} was expected (steps are numbered from 0 in file order)",
                        self.steps.len()
                    ),
                ));
            }
        } else if index + 1 != self.steps.len() as u64 {
            return Err(bad(
                m,
                topic,
                format!("message for step {index} does not follow that step's state message"),
            ));
        }
        Ok(index as usize)
    }

    /// One message on the channel of topic `CHANNELS[pos]`.
    fn read(&mut self, m: &MessageRec<'_>, pos: usize) -> Result<(), ArchiveError> {
        let topic = CHANNELS[pos].0;
        match pos {
            0 => {
                let w: StateWire = decode_json(m, topic)?;
                self.check_index(m, topic, pos, w.index)?;
                self.steps.push(DemoStep {
                    episode: w.episode,
                    step: w.step,
                    state: w.state,
                    ..DemoStep::default()
                });
                self.has_action.push(false);
                self.transition_check.push(None);
            }
            1 => {
                let w: ActionWire = decode_json(m, topic)?;
                let i = self.check_index(m, topic, pos, w.index)?;
                if self.has_action[i] {
                    return Err(bad(m, topic, format!("a second true action for step {i}")));
                }
                self.has_action[i] = true;
                self.steps[i].action = w.action;
            }
            2 => {
                let w: EffectsWire = decode_json(m, topic)?;
                let i = self.check_index(m, topic, pos, w.index)?;
                if self.steps[i].effects.is_some() {
                    return Err(bad(m, topic, format!("second effects for step {i}")));
                }
                self.steps[i].effects = Some(PerceivedEffects {
                    object: w.object,
                    continuous: w.continuous.into_iter().map(|(k, v)| (k, v.0)).collect(),
                    discrete: w.discrete,
                });
            }
            3 => {
                let w: RecognitionWire = decode_json(m, topic)?;
                let i = self.check_index(m, topic, pos, w.index)?;
                if self.steps[i].recognition.is_some() {
                    return Err(bad(m, topic, format!("a second recognition for step {i}")));
                }
                self.steps[i].recognition = Some(Recognition {
                    action: w.action,
                    posterior: w
                        .posterior
                        .into_iter()
                        .map(|p| (p.action, p.probability.0))
                        .collect(),
                });
            }
            _ => self.read_transition(m, topic, pos)?,
        }
        Ok(())
    }

    fn read_transition(
        &mut self,
        m: &MessageRec<'_>,
        topic: &str,
        pos: usize,
    ) -> Result<(), ArchiveError> {
        let w: TransitionWire = decode_json(m, topic)?;
        let i = self.check_index(m, topic, pos, w.index)?;
        if self.steps[i].transition.is_some() {
            return Err(bad(m, topic, format!("a second transition for step {i}")));
        }
        self.steps[i].transition = Some(Transition {
            next_state: w.next_state,
            outcome: w.outcome,
        });
        self.transition_check[i] = Some((w.state, w.action, m.offset, topic.to_string()));
        Ok(())
    }

    /// The steps, once every step has its true action and every transition starts from its
    /// step's (state, action).
    fn finish(self, footer_offset: u64) -> Result<Vec<DemoStep>, ArchiveError> {
        for (i, step) in self.steps.iter().enumerate() {
            if !self.has_action[i] {
                return Err(ArchiveError::Content {
                    what: format!("step {i}"),
                    record: RecordKind::FOOTER,
                    offset: footer_offset,
                    reason: format!("it has no message on '{TRUE_ACTION_TOPIC}'"),
                });
            }
            if let Some((state, action, offset, topic)) = &self.transition_check[i]
                && (*state != step.state || *action != step.action)
            {
                return Err(ArchiveError::Content {
                    what: format!("message on '{topic}'"),
                    record: RecordKind::MESSAGE,
                    offset: *offset,
                    reason: format!(
                        "transition of step {i} starts from ({state}, {action}), but the step is ({}, {})",
                        step.state, step.action
                    ),
                });
            }
        }
        Ok(self.steps)
    }
}

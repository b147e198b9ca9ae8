//! Recorded demonstrations as MCAP (format `pipeline-demonstrations`, version 2).
//!
//! One demonstration step is spread over up to five JSON-schema channels that share the step's
//! log time (step index × the recording's step duration, 1 s by default), so that a viewer
//! can plot each aspect on its own:
//! `/demo/state` (episode, step, state), `/demo/true_action` (what the demonstrator really
//! did), `/demo/effects` (object features, continuous and discretized perceived effects),
//! `/demo/recognition` (the action the robot recognised and its posterior) and
//! `/demo/transition` (the world's state transition). State and true action are required for
//! every step; the others are optional (a user's own recordings may have only state and
//! action). The Metadata record `pipeline.demonstrations` holds free-form information
//! (task, demonstrator, seed, ...), and `pipeline.timeline` the step duration.
//!
//! For Foxglove, a recording also carries `/demo/log` (`foxglove.Log`, one line per step),
//! and when the writer is given them `/demo/scene` and `/demo/tf` (`foxglove.SceneUpdate`,
//! `foxglove.FrameTransform`: the slots, objects and action in 3D) and `/demo/strip`
//! (`foxglove.CompressedImage`, an episode strip). They are views of the steps, written by
//! `write.rs` and skipped by the reader.

mod write;

pub use write::{RecordingView, write_demonstrations, write_recording};

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{ArchiveError, RecordKind};
use crate::format::{
    DEMONSTRATIONS_FORMAT, check_format, decode_json, expect_channels, require_our_layout,
    single_metadata, timeline,
};
use crate::foxglove;
use crate::jsonnum::{NUM_SCHEMA, Num};
use crate::scan::{MessageRec, scan};

pub const STATE_TOPIC: &str = "/demo/state";
pub const TRUE_ACTION_TOPIC: &str = "/demo/true_action";
pub const EFFECTS_TOPIC: &str = "/demo/effects";
pub const RECOGNITION_TOPIC: &str = "/demo/recognition";
pub const TRANSITION_TOPIC: &str = "/demo/transition";
/// The Foxglove views of the steps.
pub const SCENE_TOPIC: &str = "/demo/scene";
pub const TF_TOPIC: &str = "/demo/tf";
pub const DEMO_LOG_TOPIC: &str = "/demo/log";
pub const STRIP_TOPIC: &str = "/demo/strip";
/// Metadata record with the set's free-form information.
pub const INFO_METADATA: &str = "pipeline.demonstrations";

/// The channels a recording may have: the five the steps are read from, then the Foxglove
/// views.
const CHANNELS: [(&str, &str); 9] = [
    (STATE_TOPIC, "pipeline.demo.State"),
    (TRUE_ACTION_TOPIC, "pipeline.demo.TrueAction"),
    (EFFECTS_TOPIC, "pipeline.demo.Effects"),
    (RECOGNITION_TOPIC, "pipeline.demo.Recognition"),
    (TRANSITION_TOPIC, "pipeline.demo.Transition"),
    (SCENE_TOPIC, "foxglove.SceneUpdate"),
    (TF_TOPIC, "foxglove.FrameTransform"),
    (DEMO_LOG_TOPIC, "foxglove.Log"),
    (STRIP_TOPIC, "foxglove.CompressedImage"),
];
/// Positions in [`CHANNELS`] of the channels the steps are read from.
const STEP_CHANNELS: usize = 5;

const HEAD: &str = r#""$schema":"https://json-schema.org/draft/2020-12/schema","type":"object","additionalProperties":false"#;

fn schemas() -> [String; 9] {
    let index = r#""index":{"type":"integer","minimum":0,"description":"step number in the file; the log time is index times the recording's step duration"}"#;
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
        foxglove::SCENE_UPDATE_SCHEMA.to_string(),
        foxglove::FRAME_TRANSFORM_SCHEMA.to_string(),
        foxglove::LOG_SCHEMA.to_string(),
        foxglove::COMPRESSED_IMAGE_SCHEMA.to_string(),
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
    let version = check_format(&s, DEMONSTRATIONS_FORMAT, "demonstrations file")?;
    require_our_layout(&s)?;
    let channels: &[(&str, &str)] = if version == 1 {
        &CHANNELS[..STEP_CHANNELS]
    } else {
        &CHANNELS
    };
    let topics = expect_channels(&s, channels, "demonstrations file")?;
    let info = single_metadata(&s, INFO_METADATA)?.metadata.clone();
    let step_ns = timeline(&s, version, &["step_ns"])?["step_ns"];
    let mut reader = StepReader {
        step_ns,
        ..StepReader::default()
    };
    for m in &s.messages {
        match topics.get(&m.channel_id) {
            Some(&pos) if pos < STEP_CHANNELS => reader.read(m, pos)?,
            // The Foxglove views, derived from the steps. (scan() checked that every
            // message's channel exists.)
            _ => {}
        }
    }
    let steps = reader.finish(s.footer_offset)?;
    Ok(Demonstrations { info, steps })
}

/// The steps read so far, by index; a step is opened by its state message.
#[derive(Default)]
struct StepReader {
    /// Nanoseconds per step: a step's messages have log time index × step_ns.
    step_ns: u64,
    steps: Vec<DemoStep>,
    has_action: Vec<bool>,
    /// Per step with a transition: its (state, action) as the transition message gives
    /// them, with that message's offset and topic, checked once the step is complete.
    transition_check: Vec<Option<(String, String, u64, String)>>,
}

impl StepReader {
    /// Every message's log time must be its index times the step duration; non-state
    /// messages (`pos` > 0) must refer to a step already opened by its state message.
    fn check_index(
        &self,
        m: &MessageRec<'_>,
        topic: &str,
        pos: usize,
        index: u64,
    ) -> Result<usize, ArchiveError> {
        if index.checked_mul(self.step_ns) != Some(m.log_time) {
            return Err(bad(
                m,
                topic,
                format!(
                    "index {index} at log time {}, where {index} steps of {} ns lead",
                    m.log_time, self.step_ns
                ),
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

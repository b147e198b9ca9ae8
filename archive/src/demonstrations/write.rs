//! Writing a recording: the steps on their five channels at log time index × step duration,
//! and the Foxglove views of them (`/demo/log` always; `/demo/tf` and `/demo/scene` with a
//! [`SceneLayout`]; `/demo/strip` with a strip image). Identical input gives identical bytes.

use serde::Serialize;

use super::{
    ActionWire, CHANNELS, DemoStep, Demonstrations, EffectsWire, INFO_METADATA, PosteriorEntry,
    RecognitionWire, StateWire, TransitionWire, schemas,
};
use crate::error::ArchiveError;
use crate::format::{DEMONSTRATIONS_FORMAT, FORMAT_METADATA, TIMELINE_METADATA, format_marker};
use crate::foxglove::{
    self, CompressedImage, Log, LogLevel, SECOND_NS, SceneLayout, Time, slot_transforms, step_scene,
};
use crate::jsonnum::Num;
use crate::writer::JsonMcapWriter;

/// How a recording is laid out in time and drawn in Foxglove.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingView {
    /// One step's duration in nanoseconds (default 1 s): step `i` is logged at `i × step_ns`,
    /// so a 21-step recording spans 20 s of Foxglove's timeline.
    pub step_ns: u64,
    /// The slots and what each state's objects look like, for the 3D panel.
    pub scene: Option<SceneLayout>,
    /// A PNG of the episodes (an episode strip), for the Image panel.
    pub strip_png: Option<Vec<u8>>,
}

impl Default for RecordingView {
    fn default() -> Self {
        RecordingView {
            step_ns: SECOND_NS,
            scene: None,
            strip_png: None,
        }
    }
}

/// Writes a demonstrations file with the default view (1 s steps, no scene, no strip).
pub fn write_demonstrations(d: &Demonstrations) -> Result<Vec<u8>, ArchiveError> {
    write_recording(d, &RecordingView::default())
}

/// The channels of one file: their ids (when present) and the next sequence number of each.
struct Channels {
    ids: [Option<u16>; 9],
    seq: [u32; 9],
}

const STATE: usize = 0;
const ACTION: usize = 1;
const EFFECTS: usize = 2;
const RECOGNITION: usize = 3;
const TRANSITION: usize = 4;
const SCENE: usize = 5;
const TF: usize = 6;
const LOG: usize = 7;
const STRIP: usize = 8;

impl Channels {
    fn open(w: &mut JsonMcapWriter, view: &RecordingView) -> Result<Channels, ArchiveError> {
        let schemas = schemas();
        let mut ids = [None; 9];
        for (c, (topic, name)) in CHANNELS.iter().enumerate() {
            let wanted = match c {
                SCENE | TF => view.scene.is_some(),
                STRIP => view.strip_png.is_some(),
                _ => true,
            };
            if wanted {
                ids[c] = Some(w.add_channel(topic, name, &schemas[c])?);
            }
        }
        Ok(Channels { ids, seq: [0; 9] })
    }

    fn put<T: Serialize>(
        &mut self,
        w: &mut JsonMcapWriter,
        c: usize,
        time: u64,
        value: &T,
    ) -> Result<(), ArchiveError> {
        let Some(id) = self.ids[c] else {
            return Ok(());
        };
        w.write_json(id, u64::from(self.seq[c]), time, value)?;
        self.seq[c] += 1;
        Ok(())
    }
}

/// Writes a recording with `view`'s time base and Foxglove views.
pub fn write_recording(d: &Demonstrations, view: &RecordingView) -> Result<Vec<u8>, ArchiveError> {
    let invalid = |reason: String| ArchiveError::InvalidInput {
        what: "demonstrations".into(),
        reason,
    };
    if d.steps.len() as u64 > u64::from(u32::MAX) {
        return Err(invalid(format!("more than {} steps", u32::MAX)));
    }
    if view.step_ns == 0 {
        return Err(invalid("a step duration of 0 ns".into()));
    }
    let last = d.steps.len().saturating_sub(1) as u64;
    if last.checked_mul(view.step_ns).is_none() {
        return Err(invalid(format!(
            "{} steps of {} ns pass the end of MCAP's 64-bit nanosecond times",
            d.steps.len(),
            view.step_ns
        )));
    }
    let mut w = JsonMcapWriter::new()?;
    let mut ch = Channels::open(&mut w, view)?;
    if let Some(scene) = &view.scene {
        for tf in slot_transforms(scene, Time::from_ns(0)) {
            ch.put(&mut w, TF, 0, &tf)?;
        }
    }
    if let Some(png) = &view.strip_png {
        let image = CompressedImage {
            timestamp: Time::from_ns(0),
            frame_id: "strip".into(),
            data: foxglove::base64(png),
            format: "png".into(),
        };
        ch.put(&mut w, STRIP, 0, &image)?;
    }
    for (i, s) in d.steps.iter().enumerate() {
        let index = i as u64;
        let time = index * view.step_ns;
        write_step(&mut w, &mut ch, index, time, s)?;
        if let Some(scene) = &view.scene {
            let update = step_scene(scene, &s.state, caption(s), Time::from_ns(time))
                .map_err(|e| invalid(format!("step {i}: {e}")))?;
            ch.put(&mut w, SCENE, time, &update)?;
        }
        ch.put(&mut w, LOG, time, &step_log(s, time))?;
    }
    w.metadata(FORMAT_METADATA, format_marker(DEMONSTRATIONS_FORMAT))?;
    w.metadata(
        TIMELINE_METADATA,
        [
            ("start_ns".to_string(), "0".to_string()),
            ("step_ns".to_string(), view.step_ns.to_string()),
        ]
        .into(),
    )?;
    w.metadata(INFO_METADATA, d.info.clone())?;
    w.finish()
}

/// The step's five messages (those it has).
fn write_step(
    w: &mut JsonMcapWriter,
    ch: &mut Channels,
    index: u64,
    time: u64,
    s: &DemoStep,
) -> Result<(), ArchiveError> {
    let state = StateWire {
        index,
        episode: s.episode,
        step: s.step,
        state: s.state.clone(),
    };
    ch.put(w, STATE, time, &state)?;
    let action = ActionWire {
        index,
        action: s.action.clone(),
    };
    ch.put(w, ACTION, time, &action)?;
    if let Some(e) = &s.effects {
        let effects = EffectsWire {
            index,
            object: e.object.clone(),
            continuous: e
                .continuous
                .iter()
                .map(|(k, v)| (k.clone(), Num(*v)))
                .collect(),
            discrete: e.discrete.clone(),
        };
        ch.put(w, EFFECTS, time, &effects)?;
    }
    if let Some(r) = &s.recognition {
        let recognition = RecognitionWire {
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
        };
        ch.put(w, RECOGNITION, time, &recognition)?;
    }
    if let Some(t) = &s.transition {
        let transition = TransitionWire {
            index,
            state: s.state.clone(),
            action: s.action.clone(),
            next_state: t.next_state.clone(),
            outcome: t.outcome.clone(),
        };
        ch.put(w, TRANSITION, time, &transition)?;
    }
    Ok(())
}

/// The 3D panel's text: where in the recording and what was done.
fn caption(s: &DemoStep) -> String {
    match &s.recognition {
        Some(r) if r.action != s.action => format!(
            "episode {} step {}: {} (recognised as {})",
            s.episode, s.step, s.action, r.action
        ),
        _ => format!("episode {} step {}: {}", s.episode, s.step, s.action),
    }
}

/// The Log panel's line for a step: the transition, warning when the robot recognised
/// another action than the demonstrator's.
fn step_log(s: &DemoStep, time: u64) -> Log {
    let mut message = match &s.transition {
        Some(t) => format!("{} --{}--> {}", s.state, s.action, t.next_state),
        None => format!("{} --{}-->", s.state, s.action),
    };
    if let Some(outcome) = s.transition.as_ref().and_then(|t| t.outcome.as_ref()) {
        message.push_str(&format!(" ({outcome})"));
    }
    let mut level = LogLevel::Info;
    if let Some(r) = &s.recognition
        && r.action != s.action
    {
        message.push_str(&format!("; recognised as {}", r.action));
        level = LogLevel::Warning;
    }
    Log {
        timestamp: Time::from_ns(time),
        level: level as u8,
        message,
        name: format!("episode {} step {}", s.episode, s.step),
        file: String::new(),
        line: 0,
    }
}

//! Demonstrations and rollouts as a ROS 2 bag (`pipeline export --ros2`): each recording
//! becomes topics under its own prefix, with CDR messages a ROS 2 tool decodes without
//! anything of ours: `PREFIX/state` and `PREFIX/action` (`std_msgs/msg/String`, the state and
//! the demonstrated action), `PREFIX/recognition` (`pipeline_msgs/msg/Recognition`, defined
//! below: the recognised action and the posterior) for steps that record one, and
//! `PREFIX/next_state` (`std_msgs/msg/String`) for steps that record a transition. Step `i`
//! of a recording is logged at `i` seconds (the recordings' default step), so the bag plays
//! as the recording does. The bytes depend on the recordings only.

use super::{Ros2McapWriter, Value};
use crate::demonstrations::Demonstrations;
use crate::error::ArchiveError;

/// The definition of the recognition message, as rosbag2 stores a type's text.
pub const RECOGNITION_MSGDEF: &str = "# The action the robot recognised, and its posterior over \
the actions (actions[i] has probability probabilities[i]).\nstring action\nstring[] \
actions\nfloat64[] probabilities\n";
/// Its type name.
pub const RECOGNITION_TYPE: &str = "pipeline_msgs/msg/Recognition";

const SECOND_NS: u64 = 1_000_000_000;

fn string(s: &str) -> Value {
    Value::Message(vec![("data".into(), Value::String(s.to_string()))])
}

/// One ROS 2 MCAP file holding every `(prefix, recording)` given (a prefix such as
/// `/demonstrations`; each must be distinct, a topic name's first part).
pub fn export_ros2(recordings: &[(&str, &Demonstrations)]) -> Result<Vec<u8>, ArchiveError> {
    let mut w = Ros2McapWriter::new()?;
    for (i, (prefix, _)) in recordings.iter().enumerate() {
        let ok = prefix.starts_with('/')
            && prefix.len() > 1
            && !prefix.ends_with('/')
            && prefix[1..]
                .split('/')
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
        if !ok || recordings[..i].iter().any(|(p, _)| p == prefix) {
            return Err(ArchiveError::InvalidInput {
                what: "a ROS 2 export".into(),
                reason: format!(
                    "'{prefix}' is not a distinct topic prefix (/name, letters, digits and _)"
                ),
            });
        }
    }
    for (prefix, d) in recordings {
        let topic = |w: &mut Ros2McapWriter, name: &str, ty: &str, def: &str| {
            w.add_topic(&format!("{prefix}/{name}"), ty, def)
        };
        let mut state = topic(&mut w, "state", "std_msgs/msg/String", "string data")?;
        let mut action = topic(&mut w, "action", "std_msgs/msg/String", "string data")?;
        let mut recognition = topic(&mut w, "recognition", RECOGNITION_TYPE, RECOGNITION_MSGDEF)?;
        let mut next = topic(&mut w, "next_state", "std_msgs/msg/String", "string data")?;
        for (i, s) in d.steps.iter().enumerate() {
            let t =
                (i as u64)
                    .checked_mul(SECOND_NS)
                    .ok_or_else(|| ArchiveError::InvalidInput {
                        what: "a ROS 2 export".into(),
                        reason: format!("{prefix}: more steps than 64-bit nanosecond times hold"),
                    })?;
            w.write(&mut state, t, &string(&s.state))?;
            w.write(&mut action, t, &string(&s.action))?;
            if let Some(r) = &s.recognition {
                let v = Value::Message(vec![
                    ("action".into(), Value::String(r.action.clone())),
                    (
                        "actions".into(),
                        Value::Array(
                            r.posterior
                                .iter()
                                .map(|(a, _)| Value::String(a.clone()))
                                .collect(),
                        ),
                    ),
                    (
                        "probabilities".into(),
                        Value::Array(r.posterior.iter().map(|(_, p)| Value::Float(*p)).collect()),
                    ),
                ]);
                w.write(&mut recognition, t, &v)?;
            }
            if let Some(tr) = &s.transition {
                w.write(&mut next, t, &string(&tr.next_state))?;
            }
        }
    }
    w.finish()
}

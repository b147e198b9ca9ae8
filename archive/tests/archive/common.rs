//! Sample inputs and byte-patching helpers shared by the integration tests.

use std::collections::BTreeMap;

use archive::{
    ArtifactEntry, DemoStep, Demonstrations, EventKind, InputFile, Metric, PerceivedEffects,
    Recognition, RunArchive, RunEvent, Transition,
};

pub use testsupport::blake3_hex;

pub fn artifact(
    stage: &str,
    instance: Option<&str>,
    output: &str,
    file: &str,
    bytes: &[u8],
    keep: bool,
) -> ArtifactEntry {
    ArtifactEntry {
        stage: stage.into(),
        instance: instance.map(str::to_string),
        output: output.into(),
        file_name: file.into(),
        blake3: blake3_hex(bytes),
        size: bytes.len() as u64,
        bytes: keep.then(|| bytes.to_vec()),
    }
}

fn event(
    seq: u64,
    stage: &str,
    instance: Option<&str>,
    kind: EventKind,
    duration_ms: Option<u64>,
    message: Option<&str>,
) -> RunEvent {
    RunEvent {
        seq,
        stage: stage.into(),
        instance: instance.map(str::to_string),
        kind,
        duration_ms,
        message: message.map(str::to_string),
    }
}

/// A small run: two plain stages, a matrix stage with two instances (one failed) and a stage
/// skipped because of it, metrics, artifacts with bytes, one hash-only artifact, and two input
/// files (one outside the workspace).
pub fn sample_archive() -> RunArchive {
    use EventKind::*;
    RunArchive {
        pipeline_yaml: "seed: 7\nstages:\n  bn:\n    uses: bn_fit\n".into(),
        overrides: vec![
            ("bn.ess".into(), "1".into()),
            ("params.eta".into(), "5".into()),
            ("bn.ess".into(), "2".into()),
        ],
        lock_yaml: "bn: 1f2e\n".into(),
        environment: BTreeMap::from([
            ("arch".into(), "x86_64".into()),
            ("git_commit".into(), "0123abcd".into()),
            ("os".into(), "linux".into()),
            ("threads".into(), "2".into()),
            ("tool_version".into(), "0.1.0".into()),
        ]),
        events: vec![
            event(0, "bn", None, Planned, None, None),
            event(1, "trial", Some("eps=0.1"), Planned, None, None),
            event(2, "trial", Some("eps=0.2"), Planned, None, None),
            event(3, "bn", None, Started, None, None),
            event(4, "bn", None, Finished, Some(12), None),
            event(5, "trial", Some("eps=0.1"), Cached, None, None),
            event(6, "trial", Some("eps=0.2"), Started, None, None),
            event(
                7,
                "trial",
                Some("eps=0.2"),
                Failed,
                Some(3),
                Some("BIRL diverged: \"eta\" too large"),
            ),
            event(
                8,
                "fig9",
                None,
                Skipped,
                None,
                Some("needs trial[eps=0.2], which failed"),
            ),
        ],
        metrics: vec![
            Metric {
                stage: "bn".into(),
                instance: None,
                name: "log_ml".into(),
                value: -1322.1,
            },
            Metric {
                stage: "trial".into(),
                instance: Some("eps=0.1".into()),
                name: "err".into(),
                value: 0.0125,
            },
            Metric {
                stage: "trial".into(),
                instance: Some("eps=0.2".into()),
                name: "err".into(),
                value: f64::NAN,
            },
        ],
        artifacts: vec![
            artifact(
                "bn",
                None,
                "network",
                "network.json",
                br#"{"nodes":8}"#,
                true,
            ),
            artifact(
                "bn",
                None,
                "plot",
                "edges.svg",
                b"<svg xmlns=\"http://www.w3.org/2000/svg\"/>",
                true,
            ),
            artifact(
                "trial",
                Some("eps=0.1"),
                "result",
                "result.json",
                b"{\"err\":0.0125}",
                true,
            ),
            artifact(
                "trial",
                Some("eps=0.2"),
                "result",
                "big.bin",
                &[7u8; 300],
                false,
            ),
        ],
        inputs: vec![
            InputFile::new("datasets/world.yaml", b"objects: 3\n".to_vec()),
            InputFile::new(
                "../outside/data/trials.tsv",
                b"action\tshape\ngrasp\tbox\n".to_vec(),
            ),
        ],
    }
}

pub fn sample_demonstrations() -> Demonstrations {
    let step = |i: u32, state: &str, action: &str, next: &str, recognised: &str, p: f64| DemoStep {
        episode: i / 2,
        step: i % 2,
        state: state.into(),
        action: action.into(),
        effects: Some(PerceivedEffects {
            object: BTreeMap::from([
                ("Shape".into(), "box".into()),
                ("Size".into(), "medium".into()),
            ]),
            continuous: BTreeMap::from([
                ("ObjVel".into(), 0.031 * f64::from(i + 1)),
                ("Contact".into(), 1.5),
            ]),
            discrete: BTreeMap::from([
                ("ObjVel".into(), "slow".into()),
                ("Contact".into(), "long".into()),
            ]),
        }),
        recognition: Some(Recognition {
            action: recognised.into(),
            posterior: vec![
                ("grasp".into(), p),
                ("tap".into(), 1.0 - p - 0.01),
                ("touch".into(), 0.01),
            ],
        }),
        transition: Some(Transition {
            next_state: next.into(),
            outcome: Some("removed".into()),
        }),
    };
    Demonstrations {
        info: BTreeMap::from([
            ("task".into(), "recycling".into()),
            ("demonstrator".into(), "simulated".into()),
        ]),
        steps: vec![
            step(0, "(Box, ball)", "GrL", "(E, ball)", "grasp", 0.97),
            step(1, "(E, ball)", "TpR", "(E, E)", "tap", 0.2),
            DemoStep {
                episode: 1,
                step: 0,
                state: "(Ball, E)".into(),
                action: "TcL".into(),
                ..DemoStep::default()
            },
            step(3, "(b, B)", "TpL", "(E, B)", "tap", 0.05),
        ],
    }
}

/// Offsets of the records the patch helpers need, from a scan of an intact file.
pub struct Layout {
    pub data_end: usize,
    pub attachments: Vec<(usize, usize)>, // (offset, record length)
}

pub fn layout(bytes: &[u8]) -> Layout {
    let s = archive::scan::scan(bytes).expect("intact file");
    // DataEnd is the 13-byte record right before the summary section (or the footer).
    let summary_or_footer = if s.summary.start != 0 {
        s.summary.start
    } else {
        s.footer_offset
    };
    Layout {
        data_end: summary_or_footer as usize - 13,
        attachments: s
            .attachments
            .iter()
            .map(|a| (a.offset as usize, a.length as usize))
            .collect(),
    }
}

/// Recomputes the CRC of the attachment record at `offset` (length `len`) and the data
/// section CRC, so that a deliberately edited attachment passes every CRC check.
pub fn fix_attachment_and_data_crc(bytes: &mut [u8], offset: usize, len: usize, data_end: usize) {
    let body_end = offset + len; // crc is the last 4 bytes of the record
    let crc = crc32fast::hash(&bytes[offset + 9..body_end - 4]);
    bytes[body_end - 4..body_end].copy_from_slice(&crc.to_le_bytes());
    fix_data_crc(bytes, data_end);
}

pub fn fix_data_crc(bytes: &mut [u8], data_end: usize) {
    let crc = crc32fast::hash(&bytes[..data_end]);
    bytes[data_end + 9..data_end + 13].copy_from_slice(&crc.to_le_bytes());
}

/// Float-aware equality of archives (NaN equals NaN, -0.0 differs from 0.0).
pub fn same_archive(a: &RunArchive, b: &RunArchive) -> bool {
    let metrics_eq = a.metrics.len() == b.metrics.len()
        && a.metrics.iter().zip(&b.metrics).all(|(x, y)| {
            x.stage == y.stage
                && x.instance == y.instance
                && x.name == y.name
                && same_f64(x.value, y.value)
        });
    metrics_eq
        && a.pipeline_yaml == b.pipeline_yaml
        && a.overrides == b.overrides
        && a.lock_yaml == b.lock_yaml
        && a.environment == b.environment
        && a.events == b.events
        && a.artifacts == b.artifacts
        && a.inputs == b.inputs
}

pub fn same_f64(x: f64, y: f64) -> bool {
    (x.is_nan() && y.is_nan()) || x.to_bits() == y.to_bits()
}

pub fn same_demos(a: &Demonstrations, b: &Demonstrations) -> bool {
    a.info == b.info
        && a.steps.len() == b.steps.len()
        && a.steps.iter().zip(&b.steps).all(|(x, y)| {
            let eff = match (&x.effects, &y.effects) {
                (None, None) => true,
                (Some(e), Some(f)) => {
                    e.object == f.object
                        && e.discrete == f.discrete
                        && e.continuous.len() == f.continuous.len()
                        && e.continuous
                            .iter()
                            .zip(&f.continuous)
                            .all(|((k, v), (l, w))| k == l && same_f64(*v, *w))
                }
                _ => false,
            };
            let rec = match (&x.recognition, &y.recognition) {
                (None, None) => true,
                (Some(r), Some(s)) => {
                    r.action == s.action
                        && r.posterior.len() == s.posterior.len()
                        && r.posterior
                            .iter()
                            .zip(&s.posterior)
                            .all(|((a, p), (b, q))| a == b && same_f64(*p, *q))
                }
                _ => false,
            };
            eff && rec
                && x.episode == y.episode
                && x.step == y.step
                && x.state == y.state
                && x.action == y.action
                && x.transition == y.transition
        })
}

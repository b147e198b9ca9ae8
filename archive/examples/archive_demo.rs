//! Writes a small sample run archive and demonstrations file and prints `inspect`'s report,
//! so that the formats can be looked at with other tools:
//! `cargo run -p archive --example archive_demo -- OUT_DIR`.

use std::collections::BTreeMap;

use archive::{
    ArtifactEntry, DemoStep, Demonstrations, EventKind, InputFile, Metric, PerceivedEffects,
    Recognition, RunArchive, RunEvent, Transition, inspect, write_demonstrations,
    write_run_archive,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    let out = std::path::Path::new(&out);
    let network = br#"{"nodes":["Action","Shape"]}"#.to_vec();
    let run = RunArchive {
        started_unix_ms: 1_766_000_000_000,
        pipeline_yaml: "seed: 7\n".into(),
        overrides: vec![("params.eta".into(), "5".into())],
        lock_yaml: "bn: 1f2e\n".into(),
        environment: BTreeMap::from([("os".into(), std::env::consts::OS.into())]),
        events: vec![
            RunEvent {
                seq: 0,
                stage: "bn".into(),
                instance: None,
                kind: EventKind::Started,
                duration_ms: None,
                message: None,
            },
            RunEvent {
                seq: 1,
                stage: "bn".into(),
                instance: None,
                kind: EventKind::Finished,
                duration_ms: Some(12),
                message: None,
            },
        ],
        metrics: vec![Metric {
            stage: "bn".into(),
            instance: None,
            name: "log_ml".into(),
            value: -1322.1,
        }],
        artifacts: vec![ArtifactEntry {
            stage: "bn".into(),
            instance: None,
            output: "network".into(),
            file_name: "network.json".into(),
            blake3: blake3::hash(&network).to_hex().to_string(),
            size: network.len() as u64,
            bytes: Some(network),
        }],
        inputs: vec![InputFile::new(
            "datasets/world.yaml",
            b"objects: 3\n".to_vec(),
        )],
    };
    let bytes = write_run_archive(&run)?;
    std::fs::write(out.join("run.mcap"), &bytes)?;
    println!("{}", inspect(&bytes)?);
    let demos = Demonstrations {
        info: BTreeMap::from([("task".into(), "recycling".into())]),
        steps: vec![DemoStep {
            episode: 0,
            step: 0,
            state: "(Box, ball)".into(),
            action: "GrL".into(),
            effects: Some(PerceivedEffects {
                object: BTreeMap::from([("Shape".into(), "box".into())]),
                continuous: BTreeMap::from([("ObjVel".into(), 0.03)]),
                discrete: BTreeMap::from([("ObjVel".into(), "slow".into())]),
            }),
            recognition: Some(Recognition {
                action: "grasp".into(),
                posterior: vec![("grasp".into(), 0.9), ("tap".into(), 0.1)],
            }),
            transition: Some(Transition {
                next_state: "(E, ball)".into(),
                outcome: Some("removed".into()),
            }),
        }],
    };
    std::fs::write(out.join("demos.mcap"), write_demonstrations(&demos)?)?;
    Ok(())
}

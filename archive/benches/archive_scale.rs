//! Prints how long writing, reading and inspecting a large run archive takes (a benchmark,
//! not a test): `cargo bench -p archive --bench archive_scale [-- INSTANCES]`.
//! Each matrix instance gets four events, one metric and a 1 KiB artifact.

use std::time::Instant;

use archive::{
    ArtifactEntry, EventKind, Metric, RunArchive, RunEvent, inspect, read_run_archive,
    write_run_archive,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The first argument that is not the `--bench` that `cargo bench` appends.
    let n: u64 = std::env::args()
        .skip(1)
        .find(|a| a != "--bench")
        .and_then(|s| s.parse().ok())
        .unwrap_or(1200);
    let mut a = RunArchive {
        pipeline_yaml: "seed: 1\n".repeat(50),
        lock_yaml: "x: y\n".repeat(50),
        ..RunArchive::default()
    };
    let mut seq = 0;
    for i in 0..n {
        let instance = Some(format!("error_rate={},trial={}", i % 12, i / 12));
        for kind in [EventKind::Planned, EventKind::Started, EventKind::Finished] {
            a.events.push(RunEvent {
                seq,
                stage: "fig9_trial".into(),
                instance: instance.clone(),
                kind,
                duration_ms: (kind == EventKind::Finished).then_some(i),
                message: None,
            });
            seq += 1;
        }
        a.metrics.push(Metric {
            stage: "fig9_trial".into(),
            instance: instance.clone(),
            name: "wrong_actions".into(),
            value: i as f64 / n as f64,
        });
        let bytes: Vec<u8> = (0..1024u32).map(|j| (j as u64 * 31 + i) as u8).collect();
        a.artifacts.push(ArtifactEntry {
            stage: "fig9_trial".into(),
            instance,
            output: "result".into(),
            file_name: "result.json".into(),
            blake3: blake3::hash(&bytes).to_hex().to_string(),
            size: bytes.len() as u64,
            bytes: Some(bytes),
        });
    }
    let t = Instant::now();
    let bytes = write_run_archive(&a)?;
    let write = t.elapsed();
    let t = Instant::now();
    let back = read_run_archive(&bytes)?;
    let read = t.elapsed();
    let t = Instant::now();
    let report = inspect(&bytes)?;
    let insp = t.elapsed();
    assert_eq!(back.artifacts.len(), a.artifacts.len());
    assert!(report.all_verified());
    println!(
        "{n} instances: {} bytes; write {:.1} ms, read {:.1} ms, inspect {:.1} ms",
        bytes.len(),
        write.as_secs_f64() * 1e3,
        read.as_secs_f64() * 1e3,
        insp.as_secs_f64() * 1e3
    );
    Ok(())
}

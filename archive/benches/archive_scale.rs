//! Prints how long writing, reading and inspecting a large run archive takes, in memory and
//! from its file (a benchmark, not a test):
//! `cargo bench -p archive --bench archive_scale [-- INSTANCES [FILE]]`.
//! Each matrix instance gets four events, one metric and a 1 KiB artifact. The archive is
//! written to FILE (default: a temporary file, removed), which `pipeline inspect FILE` then
//! reads as a user would (`/usr/bin/time -v` gives its peak memory).

use std::time::Instant;

use archive::{
    ArtifactEntry, EventKind, Metric, RunArchive, RunArchiveFile, RunEvent, inspect,
    read_run_archive, write_run_archive,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The first argument that is not the `--bench` that `cargo bench` appends.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let n: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(1200);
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
    drop(back);
    let temp = tempfile::NamedTempFile::new()?;
    let path = args
        .get(1)
        .map_or_else(|| temp.path().to_path_buf(), std::path::PathBuf::from);
    std::fs::write(&path, &bytes)?;
    let t = Instant::now();
    let file = RunArchiveFile::open(&path)?;
    let from_file = file.inspect();
    let open = t.elapsed();
    assert_eq!(format!("{from_file:?}"), format!("{report:?}"));
    println!(
        "{n} instances: {} bytes; write {:.1} ms, read {:.1} ms, inspect {:.1} ms, \
         inspect from the file {:.1} ms",
        bytes.len(),
        write.as_secs_f64() * 1e3,
        read.as_secs_f64() * 1e3,
        insp.as_secs_f64() * 1e3,
        open.as_secs_f64() * 1e3
    );
    Ok(())
}

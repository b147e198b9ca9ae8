//! The corpus files that the reference Python writers made (`tests/corpus/make_python_files.py`:
//! uncompressed, zstd and lz4 chunks, files without attachments or metadata, a channel
//! without messages, a ROS 2 file), read by the scanner; damaged compressed chunks; records of
//! reserved opcodes. The expected content is the script's, restated here (20 `/pose` messages
//! `{"x": i * 0.5}` at log time 1000 + i), not what another reader says.
//!
//! `fresh_python_files_read_as_the_committed_ones` (ignored: it needs Python's `mcap` and
//! `mcap-ros2-support`; `.ci/run` installs both) runs the script into a temporary directory
//! and checks its files the same way, so a writer version that changes what the reader must
//! accept is noticed.

use std::path::Path;

use crate::common::corpus_dir;

use archive::scan::{MAX_CHUNK_UNCOMPRESSED, ScannedMcap, scan};
use archive::{read_demonstrations, read_run_archive};

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The five pose files: (name, chunk compression, has an attachment and a metadata record).
const POSE_FILES: [(&str, &str, bool); 5] = [
    ("foreign_python.mcap", "", true),
    ("zstd_python.mcap", "zstd", true),
    ("bare_python.mcap", "", false),
    ("bare_zstd_python.mcap", "zstd", false),
    ("bare_lz4_python.mcap", "lz4", false),
];

fn topic<'s>(s: &'s ScannedMcap<'_>, channel: u16) -> &'s str {
    &s.channels[&channel].topic
}

/// One pose file holds what the script wrote, and its summary is what the writer emits.
fn check_pose_file(name: &str, bytes: &[u8], compression: &str, extras: bool) {
    let s = scan(bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(s.header.library, "python-corpus-writer", "{name}");
    assert!(!s.chunks.is_empty(), "{name}");
    for c in &s.chunks {
        assert_eq!(c.compression, compression, "{name}");
    }
    assert_eq!(s.messages.len(), 20, "{name}");
    for (i, m) in s.messages.iter().enumerate() {
        assert_eq!(topic(&s, m.channel_id), "/pose", "{name}");
        assert_eq!(
            (m.log_time, m.sequence),
            (1000 + i as u64, i as u32),
            "{name}"
        );
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert_eq!(
            v,
            serde_json::json!({ "x": i as f64 * 0.5 }),
            "{name} message {i}"
        );
    }
    let topics: Vec<&str> = s.channels.values().map(|c| c.topic.as_str()).collect();
    let expected: &[&str] = if extras {
        &["/pose"]
    } else {
        &["/pose", "/silent"]
    };
    assert_eq!(topics, expected, "{name}");
    assert_eq!(s.attachments.len(), usize::from(extras), "{name}");
    assert_eq!(s.metadata.len(), usize::from(extras), "{name}");
    assert!(s.summary.statistics.is_some(), "{name}");
    assert!(s.summary.summary_offsets >= 4, "{name}");
    assert_eq!(s.summary.chunk_indexes, s.chunks.len(), "{name}");
    assert_eq!(s.summary.attachment_indexes, usize::from(extras), "{name}");
    assert!(s.unknown_records.is_empty(), "{name}");
}

/// The ROS 2 file: profile, encodings, topics and the message count the script wrote.
fn check_ros2_file(bytes: &[u8]) {
    let s = scan(bytes).unwrap();
    assert_eq!(s.header.profile, "ros2");
    assert!(s.chunks.iter().all(|c| c.compression == "zstd"));
    let mut schemas: Vec<(&str, &str)> = s
        .schemas
        .values()
        .map(|sc| (sc.name.as_str(), sc.encoding.as_str()))
        .collect();
    schemas.sort();
    assert_eq!(
        schemas,
        [
            ("geometry_msgs/msg/TwistStamped", "ros2msg"),
            ("pipeline_msgs/msg/Probe", "ros2msg"),
            ("std_msgs/msg/String", "ros2msg"),
        ]
    );
    assert!(s.channels.values().all(|c| c.message_encoding == "cdr"));
    let count = |t: &str| {
        s.messages
            .iter()
            .filter(|m| topic(&s, m.channel_id) == t)
            .count()
    };
    assert_eq!(
        [
            count("/state"),
            count("/action"),
            count("/effects"),
            count("/probe")
        ],
        [3, 3, 3, 2]
    );
}

fn check_python_files(dir: &Path) {
    for (name, compression, extras) in POSE_FILES {
        check_pose_file(name, &read(dir, name), compression, extras);
    }
    check_ros2_file(&read(dir, "ros2_python.mcap"));
}

#[test]
fn python_files_compressed_or_not_and_without_attachments_scan_in_full() {
    check_python_files(&corpus_dir());
}

/// Offset of the first Chunk record.
fn first_chunk(b: &[u8]) -> usize {
    let mut at = 8;
    while b[at] != 0x06 {
        at += 9 + u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
    }
    at
}

/// The Chunk record's `uncompressed_size` field, 25 bytes into the record.
fn set_uncompressed_size(b: &mut [u8], chunk: usize, size: u64) {
    b[chunk + 25..chunk + 33].copy_from_slice(&size.to_le_bytes());
}

fn chunk_error(b: &[u8]) -> String {
    scan(b).unwrap_err().to_string()
}

#[test]
fn damaged_compressed_chunks_are_named_and_bounded() {
    for (name, compression) in [
        ("bare_zstd_python.mcap", "zstd"),
        ("bare_lz4_python.mcap", "lz4"),
    ] {
        let base = read(&corpus_dir(), name);
        let c = first_chunk(&base);
        let declared = u64::from_le_bytes(base[c + 25..c + 33].try_into().unwrap());
        let at = format!("Chunk record (opcode 0x06) at byte offset {c}");

        let mut b = base.clone();
        set_uncompressed_size(&mut b, c, declared + 1);
        let e = chunk_error(&b);
        assert!(
            e.contains(&at)
                && e.contains(&format!(
                    "uncompressed_size is {} but the uncompressed records are {declared} bytes",
                    declared + 1
                )),
            "{name}: {e}"
        );

        let mut b = base.clone();
        set_uncompressed_size(&mut b, c, declared - 1);
        let e = chunk_error(&b);
        assert!(
            e.contains(&at) && e.contains("more than the"),
            "{name}: {e}"
        );

        let mut b = base.clone();
        set_uncompressed_size(&mut b, c, MAX_CHUNK_UNCOMPRESSED + 1);
        let e = chunk_error(&b);
        assert!(
            e.contains(&at) && e.contains("over the reader's limit"),
            "{name}: {e}"
        );

        // A flipped byte in the middle of the compressed records: the decoder or the chunk's
        // CRC of the decompressed records notices, naming the chunk.
        // opcode and length, three u64 and a u32 field, then the compression string.
        let records_len_at = c + 9 + 8 + 8 + 8 + 4 + 4 + compression.len();
        let records = records_len_at + 8;
        let mut b = base.clone();
        let len = u64::from_le_bytes(b[records_len_at..records].try_into().unwrap()) as usize;
        b[records + len / 2] ^= 0x5A;
        let e = chunk_error(&b);
        assert!(e.contains(&at), "{name}: {e}");

        // Cut inside the compressed records.
        let e = chunk_error(&base[..records + len / 2]);
        assert!(
            e.contains("truncated MCAP file: Chunk record (opcode 0x06)"),
            "{name}: {e}"
        );
    }
}

/// A minimal valid MCAP file without summary: Header, `records`, DataEnd (no CRC), Footer.
fn hand_written(records: &[(u8, Vec<u8>)]) -> Vec<u8> {
    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }
    let mut out = archive::scan::MAGIC.to_vec();
    let mut put = |op: u8, body: &[u8]| {
        out.push(op);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
    };
    put(0x01, &[string(""), string("hand")].concat());
    for (op, body) in records {
        put(*op, body);
    }
    put(0x0F, &[0; 4]);
    put(0x02, &[0; 20]);
    out.extend_from_slice(archive::scan::MAGIC);
    out
}

/// A Metadata record `pipeline.format` naming `format`, version 1.
fn format_marker(format: &str) -> Vec<u8> {
    let pair = |k: &str, v: &str| {
        let mut b = (k.len() as u32).to_le_bytes().to_vec();
        b.extend_from_slice(k.as_bytes());
        b.extend_from_slice(&(v.len() as u32).to_le_bytes());
        b.extend_from_slice(v.as_bytes());
        b
    };
    let map = [pair("format", format), pair("version", "1")].concat();
    let name = "pipeline.format";
    let mut body = (name.len() as u32).to_le_bytes().to_vec();
    body.extend_from_slice(name.as_bytes());
    body.extend_from_slice(&(map.len() as u32).to_le_bytes());
    body.extend_from_slice(&map);
    body
}

#[test]
fn records_of_reserved_opcodes_are_skipped_but_refused_in_our_files() {
    let file = hand_written(&[
        (0x0C, format_marker("pipeline-demonstrations")),
        (0x80, b"private".to_vec()),
        (0x40, b"from a later MCAP version".to_vec()),
    ]);
    let s = scan(&file).unwrap();
    // Header (8 + 9 + 12 bytes), the Metadata record, the private record, then the reserved one.
    let reserved_at = 29 + 9 + format_marker("").len() as u64 + 23 + 9 + 7;
    assert_eq!(
        s.unknown_records,
        [(archive::RecordKind(0x40), reserved_at)]
    );
    assert_eq!(s.metadata.len(), 1);
    let e = read_demonstrations(&file).unwrap_err().to_string();
    assert!(
        e.contains(&format!(
            "reserved record (opcode 0x40) at byte offset {reserved_at}: reserved opcode"
        )),
        "{e}"
    );
    // Without it, the same file is refused for what it lacks, not for the private record.
    let file = hand_written(&[
        (0x0C, format_marker("pipeline-run-archive")),
        (0x80, b"private".to_vec()),
    ]);
    let e = read_run_archive(&file).unwrap_err().to_string();
    assert!(
        e.contains("the summary section lacks the Statistics record"),
        "{e}"
    );
}

#[test]
#[ignore = "needs python3 with the mcap and mcap-ros2-support packages (pip); run with --ignored"]
fn fresh_python_files_read_as_the_committed_ones() {
    let Some(python) =
        testsupport::prerequisite::python3_with(&["mcap.writer", "mcap_ros2.writer"])
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(python)
        .arg(corpus_dir().join("make_python_files.py"))
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "make_python_files.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    check_python_files(dir.path());
}

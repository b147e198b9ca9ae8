//! The damaged-file corpus under `tests/corpus/`: truncated, corrupted (flipped bytes, bad
//! CRCs, wrong lengths, inconsistent indexes) and foreign MCAP files. Each generated case is
//! built here from a valid archive, committed as a file (so that the fuzzer starts from it),
//! and must give the error we expect, naming the record and its byte offset. Offsets are
//! taken from the `mcap` crate's summary and from the raw footer, not from our own scanner.
//!
//! Regenerate the files after a format change with `UPDATE_CORPUS=1 cargo test -p archive
//! --test archive corpus::`; the Python-written files come from `tests/corpus/make_python_files.py`.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::common::*;
use archive::{
    inspect, read_demonstrations, read_run_archive, write_demonstrations, write_run_archive,
};

fn corpus_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/corpus"))
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// Offsets of a valid file, from independent sources.
struct Offsets {
    chunk: usize,
    attachments: Vec<usize>,
    metadata: Vec<usize>,
    footer: usize,
    summary_start: usize,
    /// group opcode -> group start, from the SummaryOffset records.
    groups: BTreeMap<u8, usize>,
}

fn offsets(bytes: &[u8]) -> Offsets {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let footer = bytes.len() - 8 - 29;
    let summary_start = u64_at(bytes, footer + 9) as usize;
    let mut groups = BTreeMap::new();
    let mut at = u64_at(bytes, footer + 17) as usize;
    while at < footer {
        assert_eq!(bytes[at], 0x0E);
        groups.insert(bytes[at + 9], u64_at(bytes, at + 10) as usize);
        at += 9 + 17;
    }
    Offsets {
        chunk: summary.chunk_indexes[0].chunk_start_offset as usize,
        attachments: summary
            .attachment_indexes
            .iter()
            .map(|i| i.offset as usize)
            .collect(),
        metadata: summary
            .metadata_indexes
            .iter()
            .map(|i| i.offset as usize)
            .collect(),
        footer,
        summary_start,
        groups,
    }
}

fn fix_summary_crc(b: &mut [u8], o: &Offsets) {
    let crc = crc32fast::hash(&b[o.summary_start..o.footer + 9 + 16]);
    b[o.footer + 25..o.footer + 29].copy_from_slice(&crc.to_le_bytes());
}

fn find(b: &[u8], needle: &[u8], from: usize) -> usize {
    from + b[from..]
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap()
}

/// Which readers a case is for, and what each one's error must contain.
struct Case {
    name: &'static str,
    bytes: Vec<u8>,
    /// (reader, expected substring of the error)
    expect: Vec<(&'static str, String)>,
}

fn all(s: String) -> Vec<(&'static str, String)> {
    vec![("run", s.clone()), ("inspect", s.clone()), ("demos", s)]
}

fn run_only(s: String) -> Vec<(&'static str, String)> {
    vec![("run", s.clone()), ("inspect", s)]
}

fn cases() -> Vec<Case> {
    let base = write_run_archive(&sample_archive()).unwrap();
    let demos = write_demonstrations(&sample_demonstrations()).unwrap();
    let o = offsets(&base);
    let mut v = Vec::new();
    let mut case = |name, bytes, expect| {
        v.push(Case {
            name,
            bytes,
            expect,
        })
    };

    case(
        "empty.mcap",
        vec![],
        all("truncated MCAP file: leading magic at byte offset 0".into()),
    );
    case(
        "text_file.mcap",
        b"seed: 7\nstages: {}\n".to_vec(),
        all("not an MCAP file: the leading magic at byte offset 0 is 73 65 65 64".into()),
    );
    let mut b = base.clone();
    b[1] = b'X';
    case(
        "bad_leading_magic.mcap",
        b,
        all("not an MCAP file: the leading magic at byte offset 0".into()),
    );
    case(
        "truncated_in_header.mcap",
        base[..12].to_vec(),
        all(
            "truncated MCAP file: Header record (opcode 0x01) opcode and length at byte offset 8"
                .into(),
        ),
    );
    let cut = o.chunk + 200;
    case(
        "truncated_in_chunk.mcap",
        base[..cut].to_vec(),
        all(format!(
            "truncated MCAP file: Chunk record (opcode 0x06) at byte offset {}",
            o.chunk
        )),
    );
    case(
        "truncated_in_summary.mcap",
        base[..o.footer - 3].to_vec(),
        all(format!(
            "truncated MCAP file: SummaryOffset record (opcode 0x0E) at byte offset {}",
            o.footer - 26
        )),
    );
    let mut b = base.clone();
    let n = b.len();
    b[n - 8..].copy_from_slice(&[0; 8]);
    case(
        "no_closing_magic.mcap",
        b,
        all(format!(
            "the closing magic after the Footer record at byte offset {}",
            n - 8
        )),
    );

    // A flipped byte inside a JSON message: the chunk's CRC notices.
    let mut b = base.clone();
    let p = find(&b, br#""stage":"bn""#, o.chunk);
    b[p + 10] ^= 0x20;
    case(
        "flipped_byte_in_chunk.mcap",
        b,
        all(format!(
            "Chunk record (opcode 0x06) at byte offset {}: CRC-32 of the chunk's records",
            o.chunk
        )),
    );
    // A flipped byte inside an attachment's data: its CRC notices.
    let mut b = base.clone();
    b[o.attachments[2] + 60] ^= 0x01;
    case(
        "flipped_byte_in_attachment.mcap",
        b,
        all(format!(
            "Attachment record (opcode 0x09) at byte offset {}: CRC-32",
            o.attachments[2]
        )),
    );
    // A flipped byte in the header's library string: only the data-section CRC covers it.
    let mut b = base.clone();
    b[30] ^= 0x01;
    let data_end = o.summary_start - 13;
    case(
        "flipped_byte_in_header.mcap",
        b,
        all(format!(
            "DataEnd record (opcode 0x0F) at byte offset {data_end}: CRC-32 of the data section"
        )),
    );
    // A flipped byte in the Statistics record: the summary CRC notices.
    let mut b = base.clone();
    b[o.groups[&0x0B] + 9] ^= 0x01;
    case(
        "flipped_byte_in_statistics.mcap",
        b,
        all(format!(
            "Footer record (opcode 0x02) at byte offset {}: CRC-32 of the summary section",
            o.footer
        )),
    );
    // Statistics altered and the summary CRC recomputed: the count check notices.
    let mut b = base.clone();
    b[o.groups[&0x0B] + 9] += 1;
    fix_summary_crc(&mut b, &o);
    case(
        "wrong_message_count.mcap",
        b,
        all(format!(
            "Statistics record (opcode 0x0B) at byte offset {}: message_count is 17 but the file holds 16",
            o.groups[&0x0B]
        )),
    );
    // An attachment index with the wrong data size (CRC recomputed).
    let mut b = base.clone();
    let ai = o.groups[&0x0A];
    b[ai + 9 + 32] ^= 0x01;
    fix_summary_crc(&mut b, &o);
    case(
        "wrong_attachment_index.mcap",
        b,
        all(format!(
            "AttachmentIndex record (opcode 0x0A) at byte offset {ai}: disagrees with the Attachment record at offset {}",
            o.attachments[0]
        )),
    );
    // A record length far past the end of the file.
    let mut b = base.clone();
    let a = o.attachments[1];
    b[a + 1..a + 9].copy_from_slice(&(1u64 << 40).to_le_bytes());
    case(
        "attachment_length_too_large.mcap",
        b,
        all(format!(
            "truncated MCAP file: Attachment record (opcode 0x09) at byte offset {a} needs 1099511627785 bytes"
        )),
    );
    // A record length 4 bytes short: its last field no longer fits.
    let mut b = base.clone();
    let len = u64_at(&b, a + 1) - 4;
    b[a + 1..a + 9].copy_from_slice(&len.to_le_bytes());
    case(
        "attachment_length_short.mcap",
        b,
        all(format!(
            "Attachment record (opcode 0x09) at byte offset {a}: field 'crc' needs 4 bytes"
        )),
    );
    // A string length inside the chunk pointing past its record.
    let mut b = base.clone();
    let m = o.metadata[1];
    b[m + 9] = 0xFF;
    case(
        "metadata_name_length_wrong.mcap",
        b,
        all(format!(
            "Metadata record (opcode 0x0C) at byte offset {m}: field 'name' needs"
        )),
    );
    // An opcode no writer emits.
    let mut b = base.clone();
    b[m] = 0x33;
    case(
        "reserved_opcode.mcap",
        b,
        all(format!(
            "reserved record (opcode 0x33) at byte offset {m}: reserved opcode"
        )),
    );
    // Our content without a summary section (valid MCAP, but not as we write it).
    let mut b = base[..o.summary_start].to_vec();
    b.extend_from_slice(&[0x02, 20, 0, 0, 0, 0, 0, 0, 0]);
    b.extend_from_slice(&[0; 20]);
    b.extend_from_slice(&base[base.len() - 8..]);
    let footer = b.len() - 37;
    case(
        "no_summary.mcap",
        b,
        run_only(format!(
            "Footer record (opcode 0x02) at byte offset {footer}: the summary section lacks the Statistics record"
        )),
    );
    // The attachment's bytes replaced, every CRC recomputed: only blake3 notices.
    let mut b = base.clone();
    let l = layout(&b);
    let (off, len) = l.attachments[2];
    let p = find(&b, br#"{"nodes":8}"#, off);
    b[p + 9] = b'9';
    fix_attachment_and_data_crc(&mut b, off, len, l.data_end);
    case(
        "replaced_attachment.mcap",
        b,
        vec![
            (
                "run",
                format!(
                    "attachment 'artifacts/bn/network/network.json' (Attachment record (opcode 0x09) at byte offset {off}) does not match its recorded hash"
                ),
            ),
            ("demos", "its format is 'pipeline-run-archive'".into()),
        ],
    );
    // Our two formats read as each other.
    case(
        "demonstrations.mcap",
        demos.clone(),
        run_only("not a pipeline run archive: its format is 'pipeline-demonstrations'".into()),
    );
    case(
        "run_archive.mcap",
        base.clone(),
        vec![(
            "demos",
            "not a pipeline demonstrations file: its format is 'pipeline-run-archive'".into(),
        )],
    );
    // A valid MCAP file from the mcap crate with its default settings.
    let foreign = {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let s = w
            .add_schema("Pose", "jsonschema", br#"{"type":"object"}"#)
            .unwrap();
        let c = w.add_channel(s, "/pose", "json", &BTreeMap::new()).unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&h, br#"{"x":1}"#).unwrap();
        w.finish().unwrap();
        w.into_inner().into_inner()
    };
    case(
        "foreign_rust.mcap",
        foreign,
        all("without the 'pipeline.format' Metadata record".into()),
    );
    v
}

fn read_with(reader: &str, b: &[u8]) -> Result<(), archive::ArchiveError> {
    match reader {
        "run" => read_run_archive(b).map(|_| ()),
        "inspect" => inspect(b).map(|_| ()),
        _ => read_demonstrations(b).map(|_| ()),
    }
}

#[test]
fn generated_cases_give_the_expected_errors() {
    for c in cases() {
        for (reader, expected) in &c.expect {
            match read_with(reader, &c.bytes) {
                Ok(()) if c.name == "replaced_attachment.mcap" && *reader == "inspect" => {}
                Ok(()) => panic!("{}: {reader} accepted it", c.name),
                Err(e) => {
                    let text = e.to_string();
                    println!("{}: {reader}: {text}", c.name);
                    assert!(
                        text.contains(expected.as_str()),
                        "{}: {reader}:\n  got      {text}\n  expected …{expected}…",
                        c.name
                    );
                }
            }
        }
    }
}

#[test]
fn inspect_flags_the_replaced_attachment() {
    let c = cases()
        .into_iter()
        .find(|c| c.name == "replaced_attachment.mcap")
        .unwrap();
    let r = inspect(&c.bytes).unwrap();
    assert_eq!(r.mismatches().len(), 1);
}

#[test]
fn committed_corpus_files_match_the_generator() {
    let update = std::env::var_os("UPDATE_CORPUS").is_some();
    let mut stale = Vec::new();
    for c in cases() {
        let path = corpus_dir().join(c.name);
        if update {
            std::fs::write(&path, &c.bytes).unwrap();
        } else if std::fs::read(&path).ok().as_deref() != Some(c.bytes.as_slice()) {
            stale.push(c.name);
        }
    }
    assert!(
        stale.is_empty(),
        "corpus files out of date: {stale:?}; regenerate with UPDATE_CORPUS=1 cargo test -p archive --test archive corpus::"
    );
}

#[test]
fn python_written_foreign_files_are_refused_clearly() {
    let dir = corpus_dir();
    let foreign = std::fs::read(dir.join("foreign_python.mcap")).unwrap();
    // It is valid MCAP: the mcap crate reads it.
    assert_eq!(mcap::MessageStream::new(&foreign).unwrap().count(), 20);
    for reader in ["run", "inspect", "demos"] {
        let e = read_with(reader, &foreign).unwrap_err().to_string();
        assert!(
            e.contains("written by 'python-corpus-writer'")
                && e.contains("Header record (opcode 0x01) at byte offset 8"),
            "{e}"
        );
    }
    let zstd = std::fs::read(dir.join("zstd_python.mcap")).unwrap();
    for reader in ["run", "inspect", "demos"] {
        let e = read_with(reader, &zstd).unwrap_err().to_string();
        assert!(
            e.contains("Chunk record (opcode 0x06) at byte offset")
                && e.contains("compressed with 'zstd'"),
            "{e}"
        );
    }
}

/// Every file in the corpus directory (generated, Python-written, or added by hand after a
/// fuzzer find) goes through every reader: an error, never a panic, never a success — except
/// the intact files named here.
#[test]
fn every_corpus_file_is_rejected_without_panic() {
    let mut n = 0;
    for entry in std::fs::read_dir(corpus_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("mcap") {
            continue;
        }
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let b = std::fs::read(&path).unwrap();
        for reader in ["run", "inspect", "demos"] {
            let r = std::panic::catch_unwind(|| read_with(reader, &b));
            let r = r.unwrap_or_else(|_| panic!("{name}: {reader} panicked"));
            let intact = matches!(
                (name.as_str(), reader),
                ("run_archive.mcap", "run" | "inspect")
                    | ("demonstrations.mcap", "demos")
                    | ("replaced_attachment.mcap", "inspect")
            );
            assert_eq!(r.is_ok(), intact, "{name}: {reader}: {r:?}");
        }
        n += 1;
    }
    assert!(n >= 20, "only {n} corpus files");
}

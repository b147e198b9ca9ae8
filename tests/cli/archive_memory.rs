//! Reading and writing a run archive hold about one attachment, not the archive (issue 29.22): `inspect`
//! and `run --from-archive` read the file front to back and hash attachments as they stream
//! by, where they used to read the whole file and then copy every attachment out of it
//! (twice the archive's size); `archive` writes it into its file as it goes, where it used to
//! build it whole in memory first. The archive here holds 26 artifacts of about 3.7 MiB each,
//! made by the real binary; each command's peak resident set size must stay under half the
//! archive, which holding it whole cannot.

use crate::common::{Ws, workspace};
use testsupport::memory::run_with_peak_rss;

/// 26 instances whose one output is a JSON vector of 200,000 numbers (about 3.7 MiB).
const BIG: &str = "version: 1\nseed: 3\nstages:\n  blob:\n    uses: random_vector\n    matrix: {trial: {range: [0, 26]}}\n    params: {n: 200000, scale: \"${matrix.trial}\"}\n";

const MIB: u64 = 1 << 20;

/// A workspace that ran BIG and archived it (with the artifacts' bytes) as `big.mcap`;
/// returns it and the archive's size. Writing the archive holds far less than it too: it
/// streams into its file, one attachment at a time.
fn archived() -> (Ws, u64) {
    let ws = workspace(BIG);
    ws.ok(&["run", "-q", "-j", "2"]);
    let (r, peak) = run_with_peak_rss(&mut ws.cmd(&["archive", "-q", "-o", "big.mcap"]));
    assert_eq!(r.code, 0, "{}", r.stderr);
    let size = std::fs::metadata(ws.file("big.mcap")).unwrap().len();
    assert!(size > 80 * MIB, "the archive is only {size} bytes");
    assert!(
        peak < size / 2,
        "archive of a {} MiB archive peaked at {} MiB of memory",
        size / MIB,
        peak / MIB
    );
    (ws, size)
}

/// The streamed file is what the in-memory writer makes of the archive it holds. Run last:
/// it holds the archive three times in this process, whose memory a child started after it
/// would count as its own (Linux keeps the peak RSS of a fork across exec).
fn the_in_memory_writer_agrees(ws: &Ws) {
    let bytes = std::fs::read(ws.file("big.mcap")).unwrap();
    let again = archive::write_run_archive(&archive::read_run_archive(&bytes).unwrap()).unwrap();
    assert!(again == bytes, "the in-memory writer makes other bytes");
}

#[test]
fn inspect_and_run_from_archive_hold_far_less_than_the_archive() {
    let (ws, size) = archived();
    let (r, peak) = run_with_peak_rss(&mut ws.cmd(&["inspect", "big.mcap"]));
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("all attachments match"), "{}", r.stdout);
    assert!(
        peak < size / 2,
        "inspect of a {} MiB archive peaked at {} MiB of memory",
        size / MIB,
        peak / MIB
    );

    let other = workspace("");
    let archive = ws.file("big.mcap");
    let mut cmd = other.cmd(&[
        "run",
        "--from-archive",
        archive.to_str().unwrap(),
        "-j",
        "1",
    ]);
    let (r, peak) = run_with_peak_rss(&mut cmd);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(
        r.stderr.contains("all 52 archived artifacts reproduced"),
        "{}",
        r.stderr
    );
    assert!(
        peak < size / 2,
        "run --from-archive of a {} MiB archive peaked at {} MiB of memory",
        size / MIB,
        peak / MIB
    );
    the_in_memory_writer_agrees(&ws);
}

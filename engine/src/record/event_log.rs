//! The live event stream of a run: every [`RunEvent`] appended as one JSON line, flushed per
//! line, to `artifacts/events/RUN.jsonl` (and to `run --events FILE`) while the run goes, so
//! that another process (`pipeline ui`) can follow it. The first line says who runs (run id,
//! pid, command, experiment), the last that the run ended; a log without its end whose pid no
//! longer lives belongs to a run that was killed.
//!
//! Lines carry wall-clock times (`unix_ms`): the stream is provenance, like the run record,
//! and nothing of it reaches an artifact, a key or the lock.

use crate::base::clock::unix_ms;
use crate::base::events::{EventSink, Replay, RunEvent};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, IoSlice, Write};
use std::path::{Path, PathBuf};

/// The folder of the store that holds the event logs of recent runs.
pub const EVENTS_DIR: &str = "events";

/// How many logs [`EventLog::open`] keeps in the store (older ones are removed).
const KEEP_LOGS: usize = 50;

/// One line of an event log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogLine {
    /// The run's id: its start time in ms and its pid (`1766534400000-4242`).
    pub run: String,
    pub pid: u32,
    pub unix_ms: u64,
    /// `run_started`, an [`crate::base::events::EventKind`] name, or `run_ended`.
    pub kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seq: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_ms: Option<f64>,
    /// Why it failed or was skipped (the event's message).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub metrics: BTreeMap<String, f64>,
    /// `run_started`: the command (`run`, `exp run SWEEP`) and the experiment written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub experiment: Option<String>,
    /// `run_ended`: whether every instance succeeded, and whether Ctrl-C stopped it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ok: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<bool>,
}

impl LogLine {
    fn new(run: &str, pid: u32, kind: &str) -> LogLine {
        LogLine {
            run: run.to_string(),
            pid,
            unix_ms: unix_ms(),
            kind: kind.to_string(),
            seq: None,
            stage: None,
            instance: None,
            duration_ms: None,
            reason: None,
            metrics: BTreeMap::new(),
            command: None,
            experiment: None,
            ok: None,
            interrupted: None,
        }
    }
}

/// An [`EventSink`] that appends each event to the run's log files as it arrives.
pub struct EventLog {
    run: String,
    /// This process's id, asked once (each `getpid` is a system call; a replayed no-op of
    /// 200 stages writes 400 lines).
    pid: u32,
    files: Vec<(PathBuf, File)>,
    /// The first write that failed (reported once, by [`EventLog::finish`]); the run goes on.
    failed: Option<String>,
}

impl EventLog {
    /// Starts the logs of a run of `command` (writing `experiment`, None: the baseline): one
    /// in `store_dir/events/`, and `extra` (`--events FILE`, created or truncated) if given.
    /// An unwritable `extra` is an error; an unwritable store log is skipped with a note.
    pub fn open(
        store_dir: &Path,
        extra: Option<&Path>,
        command: &str,
        experiment: Option<&str>,
    ) -> Result<EventLog, String> {
        let pid = std::process::id();
        let run = format!("{}-{pid}", unix_ms());
        let mut log = EventLog {
            run,
            pid,
            files: Vec::new(),
            failed: None,
        };
        if let Some(path) = extra {
            let f = File::create(path).map_err(|e| format!("--events {}: {e}", path.display()))?;
            log.files.push((path.to_path_buf(), f));
        }
        let dir = store_dir.join(EVENTS_DIR);
        let own = dir.join(format!("{}.jsonl", log.run));
        // The folder is made only when missing (the usual run finds it: no mkdir and stat).
        let created = match File::create(&own) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                std::fs::create_dir_all(&dir).and_then(|_| File::create(&own))
            }
            r => r,
        };
        match created {
            Ok(f) => log.files.push((own, f)),
            Err(e) => log.failed = Some(format!("{}: {e}", own.display())),
        }
        prune(&dir, KEEP_LOGS);
        let mut first = LogLine::new(&log.run, log.pid, "run_started");
        first.command = Some(command.to_string());
        first.experiment = experiment.map(str::to_string);
        log.write(&first);
        Ok(log)
    }

    /// The run's id.
    pub fn run_id(&self) -> &str {
        &self.run
    }

    /// Appends one line to every file, flushed (an unbuffered `File`: one write per line).
    fn write(&mut self, line: &LogLine) {
        let Ok(mut text) = serde_json::to_string(line) else {
            return;
        };
        text.push('\n');
        self.write_bytes(text.as_bytes());
    }

    /// Appends whole lines to every file; the first failure is kept for [`EventLog::finish`].
    fn write_bytes(&mut self, text: &[u8]) {
        for (path, f) in &mut self.files {
            if let Err(e) = f.write_all(text)
                && self.failed.is_none()
            {
                self.failed = Some(format!("{}: {e}", path.display()));
            }
        }
    }

    /// Writes the end line; returns the first write error, if any, for a notice.
    pub fn finish(mut self, ok: bool, interrupted: bool) -> Option<String> {
        let mut last = LogLine::new(&self.run, self.pid, "run_ended");
        last.ok = Some(ok);
        last.interrupted = Some(interrupted);
        self.write(&last);
        self.failed.take()
    }
}

/// The [`LogLine`] of one event after its run fields (`run`, `pid`, `unix_ms`), borrowing
/// the event's text: the same fields in the same order, so the same bytes, without copying
/// each event's names and metrics first. A line is `{"run":…,"pid":…,"unix_ms":…,` ([`EventLog::prefix`])
/// followed by this serialized without its opening brace; a no-op record keeps these tails
/// ([`log_tails`]), so that a replayed run writes its lines without serializing them again.
#[derive(Serialize)]
struct EventTail<'a> {
    kind: &'a str,
    seq: u64,
    stage: &'a str,
    instance: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    duration_ms: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<&'a str>,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    metrics: &'a BTreeMap<String, f64>,
}

impl EventTail<'_> {
    /// Appends this tail, without its opening brace, and a newline to `text`.
    fn push(&self, text: &mut Vec<u8>) {
        let start = text.len();
        if serde_json::to_writer(&mut *text, self).is_ok() {
            text.remove(start);
            text.push(b'\n');
        } else {
            text.truncate(start);
        }
    }
}

impl<'a> EventTail<'a> {
    fn of(e: &'a RunEvent) -> EventTail<'a> {
        EventTail {
            kind: e.kind.as_str(),
            seq: e.seq,
            stage: &e.stage,
            instance: &e.instance,
            duration_ms: e.duration_ms,
            reason: e.message.as_deref(),
            metrics: &e.metrics,
        }
    }
}

/// The log lines of `events` after their run fields, one a line (see [`EventTail`]): what a
/// no-op record keeps for [`EventLog`] to write when the run is replayed.
pub fn log_tails(events: &[RunEvent]) -> Vec<u8> {
    let mut text = Vec::with_capacity(100 * events.len());
    for e in events {
        EventTail::of(e).push(&mut text);
    }
    text
}

/// The run fields every line of a log starts with.
#[derive(Serialize)]
struct LinePrefix<'a> {
    run: &'a str,
    pid: u32,
    unix_ms: u64,
}

impl EventLog {
    /// `{"run":…,"pid":…,"unix_ms":…,`: how each event line stamped `unix_ms` starts.
    fn prefix(&self, unix_ms: u64) -> Vec<u8> {
        let mut text = serde_json::to_vec(&LinePrefix {
            run: &self.run,
            pid: self.pid,
            unix_ms,
        })
        .unwrap_or_default();
        // `{…}` → `{…,`: the tail continues the object.
        text.pop();
        text.push(b',');
        text
    }

    /// Appends the line of each of `es`, stamped `unix_ms`, to `text`.
    fn push_lines(&self, text: &mut Vec<u8>, unix_ms: u64, es: &[RunEvent]) {
        let prefix = self.prefix(unix_ms);
        for e in es {
            text.extend_from_slice(&prefix);
            EventTail::of(e).push(text);
        }
    }
}

/// The lines whose tails are `tails` (see [`log_tails`]), each the run fields `prefix`
/// ([`EventLog::prefix`]) then its tail: as the slices of one vectored write, in order,
/// instead of copied into one buffer (55 KB for a replayed no-op of 200 instances, whose
/// fresh pages each cost a page fault).
fn tail_slices<'a>(prefix: &'a [u8], tails: &'a [u8]) -> Vec<IoSlice<'a>> {
    // The newlines found by a vectorized search, not a byte-by-byte split: the tails of
    // a replayed no-op of 200 instances are 50 KB (0.2 M instructions split). A last
    // tail without its newline is still a line, as `split_inclusive` gave it.
    let unended = !tails.is_empty() && tails.last() != Some(&b'\n');
    // `memchr`'s SSE2 searcher, which x86-64 always has, named directly:
    // `memchr::memchr_iter` would first ask the CPU for AVX2 (std's feature detection,
    // a dozen `cpuid` instructions, each a trap to the hypervisor on a virtual machine:
    // about 40 µs of a replayed no-op, more than AVX2 saves over SSE2 on 50 KB).
    // Elsewhere the crate's portable word-at-a-time search, which detects nothing.
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    // SAFETY: the code is compiled for SSE2 (the cfg above), so the CPU running it has it.
    let finder = unsafe { memchr::arch::x86_64::sse2::memchr::One::new_unchecked(b'\n') };
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    let finder = memchr::arch::all::memchr::One::new(b'\n');
    let ends = finder.iter(tails).map(|i| i + 1);
    let lines = ends.clone().count() + usize::from(unended);
    let mut slices = Vec::with_capacity(2 * lines);
    let mut start = 0;
    for end in ends.chain(unended.then_some(tails.len())) {
        slices.push(IoSlice::new(prefix));
        slices.push(IoSlice::new(&tails[start..end]));
        start = end;
    }
    slices
}

/// The most slices one `writev` takes (Linux's `UIO_MAXIOV`); more fail with `EINVAL`.
const MAX_SLICES: usize = 1024;

/// Writes every byte of `slices` to `f`: a `writev` per [`MAX_SLICES`] (an even number, so
/// each call writes whole lines of [`tail_slices`]), resumed where a short write stopped.
fn write_all_slices(f: &mut File, slices: &[IoSlice]) -> std::io::Result<()> {
    for chunk in slices.chunks(MAX_SLICES) {
        let mut owned = chunk.to_vec();
        let mut rest = &mut owned[..];
        while !rest.is_empty() {
            match f.write_vectored(rest) {
                Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
                Ok(n) => IoSlice::advance_slices(&mut rest, n),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(())
}

impl EventSink for EventLog {
    fn event(&mut self, e: &RunEvent) {
        self.events(std::slice::from_ref(e));
    }

    /// Every line in one write per file (a replayed no-op of 200 instances: one write, not
    /// 400), stamped with the one moment they are written.
    fn events(&mut self, es: &[RunEvent]) {
        let mut text = Vec::with_capacity(160 * es.len());
        self.push_lines(&mut text, unix_ms(), es);
        self.write_bytes(&text);
    }

    fn replays_from_log(&self) -> bool {
        true
    }

    /// The replayed run's lines from the tails its no-op record keeps, in one vectored
    /// write per file (one per [`MAX_SLICES`] slices).
    fn replay(&mut self, r: &Replay) {
        let prefix = self.prefix(unix_ms());
        let lines = tail_slices(&prefix, r.log_tails);
        for (path, f) in &mut self.files {
            if let Err(e) = write_all_slices(f, &lines)
                && self.failed.is_none()
            {
                self.failed = Some(format!("{}: {e}", path.display()));
            }
        }
    }
}

/// Removes all but the newest `keep` logs of `dir` (names start with the start time, so
/// their order is their age). One listing, each name's key parsed once, no path per log
/// kept and only the oldest picked out, not every log sorted: with 50 logs kept, every run
/// removes one, and the two listings and the sort of all cost a replayed no-op 0.25 M
/// instructions of its 1.9 M. The listing is libc's `readdir` into one buffer of names
/// ([`LogNames`]), not std's `read_dir`, which allocates and frees two names for every
/// entry (83 k instructions of a replayed no-op for 53 entries, about 20 k this way).
fn prune(dir: &Path, keep: usize) {
    let Some(mut names) = LogNames::list(dir) else {
        return;
    };
    if names.logs.len() > keep {
        // The oldest `old` by (start, pid, name), the order `list_logs` gives.
        let old = names.logs.len() - keep;
        let text = &names.text;
        names.logs.select_nth_unstable_by(old - 1, |a, b| {
            (a.0, &text[a.1.clone()]).cmp(&(b.0, &text[b.1.clone()]))
        });
        for (_, name) in &names.logs[..old] {
            names.dir.unlink(&names.text[name.clone()]);
        }
    }
}

/// The logs of a folder as [`prune`] reads them: each log's [`name_key`] and where its name
/// is in `text`, and the folder still open (to remove by name, without a path each).
struct LogNames {
    dir: Dir,
    text: Vec<u8>,
    logs: Vec<((u64, u64), std::ops::Range<usize>)>,
}

impl LogNames {
    /// None if `dir` cannot be opened (then nothing is pruned, as before).
    fn list(dir: &Path) -> Option<LogNames> {
        use std::os::unix::ffi::OsStrExt;
        let mut dir = Dir::open(dir)?;
        let mut text = Vec::with_capacity(32 * (KEEP_LOGS + 4));
        let mut logs = Vec::with_capacity(KEEP_LOGS + 4);
        while let Some(name) = dir.next_name() {
            if let Some(key) = log_name_key(std::ffi::OsStr::from_bytes(name)) {
                let start = text.len();
                text.extend_from_slice(name);
                logs.push((key, start..text.len()));
            }
        }
        Some(LogNames { dir, text, logs })
    }
}

/// A folder open for listing (libc's `DIR`), closed when dropped.
struct Dir(std::ptr::NonNull<libc::DIR>);

impl Dir {
    fn open(path: &Path) -> Option<Dir> {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
        // SAFETY: `c` is a NUL-terminated path; a null result is an error, checked.
        std::ptr::NonNull::new(unsafe { libc::opendir(c.as_ptr()) }).map(Dir)
    }

    /// The next entry's name but `.` and `..` (valid until the next call); None at the end
    /// of the listing or on an error (as std's `read_dir().flatten()` stops or skips).
    fn next_name(&mut self) -> Option<&[u8]> {
        loop {
            // SAFETY: the stream is open (owned by `self`); a null result ends the listing.
            let ent = unsafe { libc::readdir(self.0.as_ptr()) };
            if ent.is_null() {
                return None;
            }
            // SAFETY: `d_name` of an entry readdir returned is NUL-terminated, and stays
            // valid until the next readdir of this stream, which needs `&mut self`.
            let name = unsafe { std::ffi::CStr::from_ptr((*ent).d_name.as_ptr()) }.to_bytes();
            if name != b"." && name != b".." {
                return Some(name);
            }
        }
    }

    /// Removes the file `name` of this folder; a failure is ignored (as pruning did).
    fn unlink(&self, name: &[u8]) {
        let Ok(c) = std::ffi::CString::new(name) else {
            return;
        };
        // SAFETY: the stream is open, its descriptor valid; `c` is NUL-terminated.
        unsafe {
            libc::unlinkat(libc::dirfd(self.0.as_ptr()), c.as_ptr(), 0);
        }
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        // SAFETY: opened by `Dir::open`, closed once, here.
        unsafe {
            libc::closedir(self.0.as_ptr());
        }
    }
}

/// [`name_key`] of a file name of the events folder if [`is_log`] says it is a log, read from
/// the name's bytes (the same answers, without `Path`'s component parsing, twice per log, of
/// every run's pruning).
fn log_name_key(name: &std::ffi::OsStr) -> Option<(u64, u64)> {
    let b = name.as_encoded_bytes();
    // `Path::extension`: after the last dot, unless nothing precedes that dot.
    let stem = b.strip_suffix(b".jsonl").filter(|s| !s.is_empty())?;
    let stem = std::str::from_utf8(stem).unwrap_or("");
    let mut parts = stem.splitn(2, '-').map(|s| s.parse::<u64>().unwrap_or(0));
    Some((parts.next().unwrap_or(0), parts.next().unwrap_or(0)))
}

/// Whether a file of the events folder is a log.
fn is_log(p: &Path) -> bool {
    p.extension().is_some_and(|x| x == "jsonl")
}

/// The event logs in `dir`, oldest first.
pub fn list_logs(dir: &Path) -> Vec<PathBuf> {
    let mut logs: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| is_log(p))
        .collect();
    // Each name parsed once, not once per comparison (a run lists the 50 kept logs).
    logs.sort_by_cached_key(|p| (name_key(p), p.clone()));
    logs
}

/// A log's start time and pid from its name (`MS-PID.jsonl`), for ordering.
fn name_key(p: &Path) -> (u64, u64) {
    let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
    let mut parts = stem.splitn(2, '-').map(|s| s.parse::<u64>().unwrap_or(0));
    (parts.next().unwrap_or(0), parts.next().unwrap_or(0))
}

/// The lines of a log that parse (a line being written when it is read is left out).
pub fn read_log(path: &Path) -> Vec<LogLine> {
    let Ok(f) = File::open(path) else {
        return Vec::new();
    };
    std::io::BufReader::new(f)
        .lines()
        .map_while(Result::ok)
        .filter_map(|l| serde_json::from_str(&l).ok())
        .collect()
}

/// How a logged run stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RunLiveness {
    /// No end line yet and its process lives.
    Running,
    /// Ended with every instance done.
    Succeeded,
    /// Ended with failures.
    Failed,
    /// Ended by Ctrl-C.
    Interrupted,
    /// No end line and its process is gone: killed or crashed.
    Crashed,
}

/// How the run whose log is `lines` stands (see [`RunLiveness`]).
pub fn liveness(lines: &[LogLine]) -> RunLiveness {
    match lines.iter().rev().find(|l| l.kind == "run_ended") {
        Some(end) if end.interrupted == Some(true) => RunLiveness::Interrupted,
        Some(end) if end.ok == Some(true) => RunLiveness::Succeeded,
        Some(_) => RunLiveness::Failed,
        None if lines.first().is_some_and(|l| pid_lives(l.pid)) => RunLiveness::Running,
        None => RunLiveness::Crashed,
    }
}

/// Whether process `pid` exists (signal 0 checks without sending anything).
pub fn pid_lives(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: kill with signal 0 sends nothing; it only asks whether the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::events::EventKind;

    fn event(seq: u64, kind: EventKind) -> RunEvent {
        RunEvent {
            seq,
            stage: "a".into(),
            instance: "a".into(),
            kind,
            duration_ms: None,
            message: None,
            metrics: BTreeMap::new(),
        }
    }

    #[test]
    fn an_event_line_is_the_bytes_of_its_log_line() {
        let dir = tempfile::tempdir().unwrap();
        let log = EventLog::open(dir.path(), None, "run", None).unwrap();
        let mut full = event(7, EventKind::Failed);
        full.stage = "s \"q\"".into();
        full.instance = "s[k=1]".into();
        full.duration_ms = Some(1.5);
        full.message = Some("exit 1\nline".into());
        full.metrics = BTreeMap::from([("m".to_string(), 0.25), ("a".to_string(), -3.0)]);
        for e in [event(0, EventKind::Planned), full] {
            let mut text = Vec::new();
            log.push_lines(&mut text, 1234, std::slice::from_ref(&e));
            let mut line = LogLine::new(&log.run, log.pid, e.kind.as_str());
            line.unix_ms = 1234;
            line.seq = Some(e.seq);
            line.stage = Some(e.stage.clone());
            line.instance = Some(e.instance.clone());
            line.duration_ms = e.duration_ms;
            line.reason = e.message.clone();
            line.metrics = e.metrics.clone();
            let want = serde_json::to_string(&line).unwrap() + "\n";
            assert_eq!(String::from_utf8(text).unwrap(), want);
            // As a no-op record keeps it and a replay writes it: the same line.
            let tails = log_tails(std::slice::from_ref(&e));
            let mut replayed = Vec::new();
            push_tails(&log, &mut replayed, 1234, &tails);
            assert_eq!(String::from_utf8(replayed).unwrap(), want);
        }
    }

    #[test]
    fn a_log_names_key_from_its_bytes_is_the_paths() {
        let parts = [
            "",
            ".",
            "-",
            "1",
            "17",
            "x",
            "jsonl",
            ".jsonl",
            ".json",
            "é",
            "99999999999999999999",
        ];
        for a in parts {
            for b in parts {
                for c in parts {
                    let name = format!("{a}{b}{c}");
                    if name.is_empty() || name == "." || name == ".." {
                        continue;
                    }
                    let p = Path::new(&name);
                    let want = is_log(p).then(|| name_key(p));
                    assert_eq!(log_name_key(std::ffi::OsStr::new(&name)), want, "{name:?}");
                }
            }
        }
    }

    /// The bytes a replay writes for `tails` stamped `unix_ms`: its slices, joined.
    fn push_tails(log: &EventLog, text: &mut Vec<u8>, unix_ms: u64, tails: &[u8]) {
        let prefix = log.prefix(unix_ms);
        for s in tail_slices(&prefix, tails) {
            text.extend_from_slice(&s);
        }
    }

    #[test]
    fn a_replay_writes_every_line_whole_to_both_files_past_one_writevs_slices() {
        // 700 events are 1,400 slices: two `writev` calls of whole lines.
        let dir = tempfile::tempdir().unwrap();
        let extra = dir.path().join("extra.jsonl");
        let mut log = EventLog::open(dir.path(), Some(&extra), "run", None).unwrap();
        let es: Vec<RunEvent> = (0..700).map(|i| event(i, EventKind::Cached)).collect();
        let tails = log_tails(&es);
        log.replay(&Replay {
            count: es.len(),
            events: &[],
            log_tails: &tails,
        });
        let own = list_logs(&dir.path().join(EVENTS_DIR));
        // Each event's line as written live, stamped with the moment the replay wrote.
        let unix_ms = read_log(&own[0])[1].unix_ms;
        let mut want = Vec::new();
        log.push_lines(&mut want, unix_ms, &es);
        let want = String::from_utf8(want).unwrap();
        assert_eq!(log.finish(true, false), None);
        for p in [&own[0], &extra] {
            let text = std::fs::read_to_string(p).unwrap();
            let lines: Vec<&str> = text.lines().collect();
            assert_eq!(lines.len(), 702, "{}", p.display());
            assert_eq!(read_log(p).len(), 702, "{}", p.display());
            // Between the start and end lines, the events' lines, whole and in order.
            assert_eq!(lines[1..701].join("\n") + "\n", want, "{}", p.display());
        }
    }

    #[test]
    fn replayed_tails_are_the_lines_of_their_events_each_whole() {
        let dir = tempfile::tempdir().unwrap();
        let log = EventLog::open(dir.path(), None, "run", None).unwrap();
        let es: Vec<RunEvent> = (0..5).map(|i| event(i, EventKind::Cached)).collect();
        let mut want = Vec::new();
        log.push_lines(&mut want, 99, &es);
        let mut replayed = Vec::new();
        push_tails(&log, &mut replayed, 99, &log_tails(&es));
        assert_eq!(
            String::from_utf8(replayed).unwrap(),
            String::from_utf8(want).unwrap()
        );
        // A last tail cut of its newline is still one line; no tails, no lines.
        let mut cut = Vec::new();
        push_tails(&log, &mut cut, 99, b"\"a\":1}\n\"b\":2}");
        let prefix = String::from_utf8(log.prefix(99)).unwrap();
        let cut = String::from_utf8(cut).unwrap();
        assert_eq!(cut, format!("{prefix}\"a\":1}}\n{prefix}\"b\":2}}"));
        let mut none = Vec::new();
        push_tails(&log, &mut none, 99, b"");
        assert!(none.is_empty());
    }

    #[test]
    fn a_log_holds_start_events_and_end_in_order_in_both_files() {
        let dir = tempfile::tempdir().unwrap();
        let extra = dir.path().join("extra.jsonl");
        let mut log = EventLog::open(dir.path(), Some(&extra), "run", None).unwrap();
        log.event(&event(0, EventKind::Planned));
        let own = list_logs(&dir.path().join(EVENTS_DIR));
        assert_eq!(own.len(), 1);
        // Written as it goes: the second process sees the event before the run ends.
        let now = read_log(&own[0]);
        assert_eq!(now.len(), 2);
        assert_eq!(liveness(&now), RunLiveness::Running);
        assert_eq!(log.finish(true, false), None);
        for p in [&own[0], &extra] {
            let lines = read_log(p);
            let kinds: Vec<&str> = lines.iter().map(|l| l.kind.as_str()).collect();
            assert_eq!(kinds, ["run_started", "planned", "run_ended"]);
            assert_eq!(lines[1].pid, std::process::id());
            assert_eq!(liveness(&lines), RunLiveness::Succeeded);
        }
    }

    #[test]
    fn a_log_without_its_end_whose_process_is_gone_is_a_crash() {
        let mut line = LogLine::new("1-1", 1, "run_started");
        // Beyond the largest pid Linux hands out (4194304).
        line.pid = 999_999_999;
        assert_eq!(liveness(&[line]), RunLiveness::Crashed);
    }

    #[test]
    fn only_the_newest_logs_are_kept_oldest_first_by_start_time() {
        let dir = tempfile::tempdir().unwrap();
        for ms in [5, 30, 100, 7] {
            std::fs::write(dir.path().join(format!("{ms}-1.jsonl")), "").unwrap();
        }
        prune(dir.path(), 2);
        let names: Vec<String> = list_logs(dir.path())
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["30-1.jsonl", "100-1.jsonl"]);
    }

    #[test]
    fn pruning_keeps_the_newest_by_start_then_pid_and_leaves_other_files() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["5-2", "5-1", "9-1", "3-7", "5-10", "12-1"] {
            std::fs::write(dir.path().join(format!("{name}.jsonl")), "").unwrap();
        }
        std::fs::write(dir.path().join("0-1.txt"), "").unwrap();
        prune(dir.path(), 3);
        let names: Vec<String> = list_logs(dir.path())
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["5-10.jsonl", "9-1.jsonl", "12-1.jsonl"]);
        assert!(dir.path().join("0-1.txt").exists());
    }
}

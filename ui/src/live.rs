//! `/events`: the run event logs of the workspace as server-sent events. Each line a run
//! appends is sent as it arrives (`data:` its JSON); a run that starts while the page is open
//! appears through its new log; a run whose process died without its end line is announced
//! once as `run_crashed`. A connection ends when the browser goes away.

use engine::record::event_log::{LogLine, RunLiveness, list_logs, liveness, pid_lives, read_log};
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often the logs are looked at.
const POLL: Duration = Duration::from_millis(150);
/// How often a silent stream sends a comment (which also finds a browser that went away).
const HEARTBEAT: Duration = Duration::from_secs(5);

/// Where one log has been read to, and whether its run is known to be over.
struct Follow {
    offset: u64,
    over: bool,
}

/// Streams the logs of `dir` to `out` until a write fails. Runs that are still going are sent
/// from their start (the page shows their progress so far); ended ones are skipped.
pub fn stream(dir: &Path, mut out: impl Write) {
    let mut follows: BTreeMap<PathBuf, Follow> = BTreeMap::new();
    for p in list_logs(dir) {
        let lines = read_log(&p);
        let running = liveness(&lines) == RunLiveness::Running;
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        follows.insert(
            p,
            Follow {
                offset: if running { 0 } else { len },
                over: !running,
            },
        );
    }
    let mut last_write = Instant::now();
    loop {
        for p in list_logs(dir) {
            let f = follows.entry(p.clone()).or_insert(Follow {
                offset: 0,
                over: false,
            });
            let mut sent = send_new_lines(&p, f, &mut out);
            if !f.over && sent.is_ok() {
                sent = announce_crash(&p, f, &mut out);
            }
            match sent {
                Err(_) => return,
                Ok(true) => last_write = Instant::now(),
                Ok(false) => {}
            }
        }
        if last_write.elapsed() >= HEARTBEAT {
            if out
                .write_all(b": alive\n\n")
                .and_then(|_| out.flush())
                .is_err()
            {
                return;
            }
            last_write = Instant::now();
        }
        std::thread::sleep(POLL);
    }
}

/// Sends the complete lines of `path` after `f.offset`; whether anything was sent.
fn send_new_lines(path: &Path, f: &mut Follow, out: &mut impl Write) -> std::io::Result<bool> {
    let Ok(mut file) = std::fs::File::open(path) else {
        return Ok(false);
    };
    if file.seek(SeekFrom::Start(f.offset)).is_err() {
        return Ok(false);
    }
    let mut buf = Vec::new();
    if file.read_to_end(&mut buf).is_err() {
        return Ok(false);
    }
    // Only whole lines: the one being written is read next time.
    let Some(end) = buf.iter().rposition(|b| *b == b'\n') else {
        return Ok(false);
    };
    for line in buf[..end].split(|b| *b == b'\n') {
        let text = String::from_utf8_lossy(line);
        if text.trim().is_empty() {
            continue;
        }
        if text.contains("\"kind\":\"run_ended\"") {
            f.over = true;
        }
        write!(out, "data: {text}\n\n")?;
    }
    out.flush()?;
    f.offset += end as u64 + 1;
    Ok(true)
}

/// Announces once that the run of `path` died: its process is gone and, read once more
/// after that was seen, its log still has no end line.
fn announce_crash(path: &Path, f: &mut Follow, out: &mut impl Write) -> std::io::Result<bool> {
    let Some(first) = first_line(path) else {
        return Ok(false);
    };
    if pid_lives(first.pid) {
        return Ok(false);
    }
    let sent = send_new_lines(path, f, out)?;
    if f.over {
        return Ok(sent);
    }
    f.over = true;
    let event = serde_json::json!({"kind": "run_crashed", "run": first.run, "pid": first.pid});
    write!(out, "data: {event}\n\n")?;
    out.flush()?;
    Ok(true)
}

/// The first line of a log (who runs it).
fn first_line(path: &Path) -> Option<LogLine> {
    let f = std::fs::File::open(path).ok()?;
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(f), &mut line).ok()?;
    serde_json::from_str(&line).ok()
}

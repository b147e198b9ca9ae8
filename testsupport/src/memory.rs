//! How much memory a program under test needed: the peak resident set size the kernel
//! reports for the process when it ends (`wait4`'s `ru_maxrss`), so that a test can bound
//! what a command holds (a file read twice, a whole archive kept) without a profiler.
//! Per process, unlike `getrusage(RUSAGE_CHILDREN)`, whose maximum mixes every child the
//! test binary's parallel tests ever waited for.

use crate::Run;
use std::io::Read;
use std::process::{Command, Stdio};

/// Runs `cmd` to its end and returns what it gave and its peak resident set size in bytes
/// (Linux reports `ru_maxrss` in KiB).
// The child is reaped by `wait4` below, which clippy does not see.
#[allow(clippy::zombie_processes)]
pub fn run_with_peak_rss(cmd: &mut Command) -> (Run, u64) {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
    // Drained on threads, so that the child never blocks on a full pipe.
    let drain = |pipe: Option<Box<dyn Read + Send>>| {
        std::thread::spawn(move || {
            let mut out = Vec::new();
            if let Some(mut p) = pipe {
                let _ = p.read_to_end(&mut out);
            }
            String::from_utf8_lossy(&out).into_owned()
        })
    };
    let stdout = drain(
        child
            .stdout
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let stderr = drain(
        child
            .stderr
            .take()
            .map(|p| Box::new(p) as Box<dyn Read + Send>),
    );
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: plain-data out-parameters for wait4; the child is ours and not yet reaped
    // (std's `Child` reaps only in `wait`, which is never called on it).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(reaped, pid, "wait4({pid}) failed");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    let run = Run {
        code,
        stdout: stdout.join().unwrap_or_default(),
        stderr: stderr.join().unwrap_or_default(),
    };
    (run, usage.ru_maxrss as u64 * 1024)
}

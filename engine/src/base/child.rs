//! Waiting for a child process without polling: one `poll(2)` over its stdout, its stderr and
//! a descriptor that becomes readable when it exits (a pidfd; on kernels without one, a pipe
//! written by a thread blocked in `waitid`), bounded by one deadline.
//!
//! Used by `command` stages and the SLURM client commands: a stage's end costs no sleep, and
//! a child that keeps its pipes open (a background process holding stdout) or never exits
//! cannot hold the caller past the deadline.

use std::io::Read;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::process::{Child, ExitStatus};
use std::time::Instant;

/// What to do while waiting.
#[derive(Debug, Clone, Copy)]
pub struct Supervision {
    /// When to give up: the child (and its group) is killed if it is still running.
    pub deadline: Instant,
    /// Keep only the last this many bytes of each pipe (None: everything).
    pub keep_tail: Option<usize>,
    /// The child leads a process group of its own: kill the whole group when the child
    /// exits and at the deadline, so that no process it started outlives it.
    pub kill_group: bool,
}

/// How a supervised child ended.
#[derive(Debug)]
pub struct Finished {
    /// Its exit status; None when it was killed at the deadline.
    pub status: Option<ExitStatus>,
    pub stdout: Vec<u8>,
    pub stderr: Vec<u8>,
    /// It exited, but a process outside its group still held a pipe open at the deadline
    /// (what it wrote after that is lost).
    pub pipes_held: bool,
}

/// A descriptor that becomes readable when `pid` exits (it stays a zombie until reaped).
fn exit_notifier(pid: i32) -> std::io::Result<OwnedFd> {
    // SAFETY: pidfd_open(2) on our own child; the result is a new descriptor or -1.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
    if fd >= 0 {
        // SAFETY: the descriptor was just created and is owned by nobody else.
        return Ok(unsafe { OwnedFd::from_raw_fd(fd as RawFd) });
    }
    let mut ends = [0 as RawFd; 2];
    // SAFETY: pipe(2) fills two descriptors.
    if unsafe { libc::pipe(ends.as_mut_ptr()) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: both were just created.
    let (read, write) = unsafe { (OwnedFd::from_raw_fd(ends[0]), OwnedFd::from_raw_fd(ends[1])) };
    std::thread::spawn(move || {
        // SAFETY: waitid(2) with WNOWAIT leaves the child to be reaped by its owner.
        unsafe {
            let mut info: libc::siginfo_t = std::mem::zeroed();
            libc::waitid(
                libc::P_PID,
                pid as libc::id_t,
                &mut info,
                libc::WEXITED | libc::WNOWAIT,
            );
        }
        drop(write);
    });
    Ok(read)
}

/// One pipe being read: its descriptor and what has been kept of it.
struct Pipe<R> {
    reader: Option<R>,
    kept: Vec<u8>,
}

impl<R: Read + AsRawFd> Pipe<R> {
    fn fd(&self) -> RawFd {
        self.reader.as_ref().map_or(-1, |r| r.as_raw_fd())
    }
    /// Reads what is there (poll said it is readable); at end of file the pipe is closed.
    fn read_some(&mut self, keep_tail: Option<usize>) {
        let mut buf = [0u8; 16 * 1024];
        let Some(r) = self.reader.as_mut() else {
            return;
        };
        match r.read(&mut buf) {
            Ok(0) => self.reader = None,
            Ok(n) => {
                self.kept.extend_from_slice(&buf[..n]);
                if let Some(tail) = keep_tail
                    && self.kept.len() > 2 * tail
                {
                    self.kept.drain(..self.kept.len() - tail);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => self.reader = None,
        }
    }
    fn into_kept(mut self, keep_tail: Option<usize>) -> Vec<u8> {
        if let Some(tail) = keep_tail
            && self.kept.len() > tail
        {
            self.kept.drain(..self.kept.len() - tail);
        }
        self.kept
    }
}

fn kill(pid: i32, group: bool) {
    // SAFETY: kill(2) on our own child (or the group it leads); it is not yet reaped, so
    // the id cannot have been reused. Failure (already gone) is harmless.
    unsafe {
        libc::kill(if group { -pid } else { pid }, libc::SIGKILL);
    }
}

/// Waits for `child` (spawned with piped stdout and stderr) to exit and for its pipes to
/// close, reading both as they fill, until `how.deadline`.
pub fn supervise(child: &mut Child, how: Supervision) -> std::io::Result<Finished> {
    let pid = child.id() as i32;
    let exited = exit_notifier(pid)?;
    let mut out = Pipe {
        reader: child.stdout.take(),
        kept: Vec::new(),
    };
    let mut err = Pipe {
        reader: child.stderr.take(),
        kept: Vec::new(),
    };
    let mut status: Option<ExitStatus> = None;
    let mut timed_out = false;
    loop {
        let pending = status.is_none() || out.reader.is_some() || err.reader.is_some();
        if !pending {
            break;
        }
        let left = how.deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            timed_out = true;
            break;
        }
        let mut fds = [
            poll_fd(out.fd()),
            poll_fd(err.fd()),
            poll_fd(if status.is_none() {
                exited.as_raw_fd()
            } else {
                -1
            }),
        ];
        let ms = left.as_millis().clamp(1, i32::MAX as u128) as libc::c_int;
        // SAFETY: poll(2) on three initialised pollfd entries (negative fds are ignored).
        let n = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return Err(e);
        }
        if fds[0].revents != 0 {
            out.read_some(how.keep_tail);
        }
        if fds[1].revents != 0 {
            err.read_some(how.keep_tail);
        }
        if fds[2].revents != 0 {
            if how.kill_group {
                kill(pid, true);
            }
            status = Some(child.wait()?);
        }
    }
    let mut pipes_held = false;
    if timed_out {
        if status.is_none() {
            kill(pid, how.kill_group);
            child.wait()?;
        } else {
            pipes_held = true;
        }
    }
    Ok(Finished {
        status,
        stdout: out.into_kept(how.keep_tail),
        stderr: err.into_kept(how.keep_tail),
        pipes_held,
    })
}

fn poll_fd(fd: RawFd) -> libc::pollfd {
    libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::{Command, Stdio};
    use std::time::Duration;

    fn spawn(script: &str) -> Child {
        let mut c = Command::new("sh");
        c.args(["-c", script])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        c.spawn().unwrap()
    }

    fn how(secs: u64) -> Supervision {
        Supervision {
            deadline: Instant::now() + Duration::from_secs(secs),
            keep_tail: Some(8),
            kill_group: true,
        }
    }

    #[test]
    fn a_quick_child_is_seen_at_once_with_its_output_tails() {
        let start = Instant::now();
        let f = supervise(
            &mut spawn("echo 0123456789abc; echo e >&2; exit 3"),
            how(30),
        )
        .unwrap();
        assert_eq!(f.status.unwrap().code(), Some(3));
        assert_eq!(f.stdout, b"6789abc\n");
        assert_eq!(f.stderr, b"e\n");
        assert!(start.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn a_background_process_holding_stdout_is_killed_with_the_group() {
        let start = Instant::now();
        let f = supervise(&mut spawn("sleep 30 & echo done"), how(20)).unwrap();
        assert!(f.status.unwrap().success());
        assert!(!f.pipes_held);
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{:?}",
            start.elapsed()
        );
    }

    #[test]
    fn the_deadline_kills_a_child_that_runs_on() {
        let start = Instant::now();
        let f = supervise(&mut spawn("sleep 30"), how(1)).unwrap();
        assert!(f.status.is_none());
        assert!(start.elapsed() < Duration::from_secs(10));
    }
}

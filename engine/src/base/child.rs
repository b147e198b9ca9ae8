//! Waiting for a child process without polling: one `poll(2)` over its stdout, its stderr and
//! a descriptor that becomes readable when it exits (a pidfd; on kernels without one, a pipe
//! written by a thread blocked in `waitid`), bounded by one deadline.
//!
//! Used by `command` stages and the SLURM client commands: a stage's end costs no sleep, and
//! a child that keeps its pipes open (a background process holding stdout) or never exits
//! cannot hold the caller past the deadline.
//!
//! A caller that makes the pipes itself ([`pipes`], [`supervise_holding`]) keeps their write
//! ends open until the child has exited, so that the child's exit wakes the wait once: with
//! only the child holding them, the pipes hang up as the exiting child closes its files, a
//! moment before the exit descriptor becomes readable, and the caller would wake for the
//! hang-up, find the child not yet exited and sleep again (two wake-ups a child instead of
//! one).

use std::fs::File;
use std::io::Read;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::process::{Child, ExitStatus, Stdio};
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

/// A child the supervision waits for: std's [`Child`], or one [`crate::base::spawn`] started.
pub trait Reapable {
    fn pid(&self) -> i32;
    /// Waits for the exit and reaps the child.
    fn reap(&mut self) -> std::io::Result<ExitStatus>;
}

impl Reapable for Child {
    fn pid(&self) -> i32 {
        self.id() as i32
    }
    fn reap(&mut self) -> std::io::Result<ExitStatus> {
        self.wait()
    }
}

impl Reapable for crate::base::spawn::Spawned {
    fn pid(&self) -> i32 {
        self.id() as i32
    }
    fn reap(&mut self) -> std::io::Result<ExitStatus> {
        self.wait()
    }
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

/// The read ends of a child's stdout and stderr pipes, made by [`pipes`].
pub struct Pipes {
    out: File,
    err: File,
}

/// A stdout and a stderr pipe for a child: the read ends, and the write ends as the
/// [`Stdio`] to give the child's [`std::process::Command`] (which owns them until it is dropped: see
/// [`supervise_holding`]). Both ends are close-on-exec, so no other child inherits them.
pub fn pipes() -> std::io::Result<(Pipes, Stdio, Stdio)> {
    let (p, out_write, err_write) = pipe_fds()?;
    Ok((p, out_write.into(), err_write.into()))
}

/// [`pipes`] with the write ends as descriptors (for [`crate::base::spawn::ChildSpec`]),
/// to be held until the child has exited.
pub fn pipe_fds() -> std::io::Result<(Pipes, OwnedFd, OwnedFd)> {
    let (out, out_write) = pipe()?;
    let (err, err_write) = pipe()?;
    Ok((Pipes { out, err }, out_write, err_write))
}

fn pipe() -> std::io::Result<(File, OwnedFd)> {
    let mut ends = [0 as RawFd; 2];
    // SAFETY: pipe2(2) fills two descriptors.
    if unsafe { libc::pipe2(ends.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: both were just created and are owned by nobody else.
    unsafe { Ok((File::from_raw_fd(ends[0]), OwnedFd::from_raw_fd(ends[1]))) }
}

/// One pipe being read: its descriptor and what has been kept of it.
struct Pipe<R> {
    reader: Option<R>,
    kept: Vec<u8>,
}

/// The most one read of a pipe takes.
const READ_SIZE: usize = 16 * 1024;

impl<R: Read + AsRawFd> Pipe<R> {
    fn fd(&self) -> RawFd {
        self.reader.as_ref().map_or(-1, |r| r.as_raw_fd())
    }
    /// Reads what is there (poll reported `revents` for it); at end of file the pipe is
    /// closed. A hang-up with nothing to read (`POLLHUP` without `POLLIN`: every write end
    /// closed, the pipe empty) is the end of file without the `read` that would return 0:
    /// most commands print nothing, so that read was two system calls a stage.
    fn read_some(&mut self, revents: libc::c_short, keep_tail: Option<usize>) {
        if revents & libc::POLLHUP != 0 && revents & libc::POLLIN == 0 {
            self.reader = None;
            return;
        }
        let Some(r) = self.reader.as_mut() else {
            return;
        };
        // Read into a buffer left uninitialised, not a zeroed one: most reads are the end
        // of file of a command that printed nothing, and zeroing 16 KiB for each was a tenth
        // of a forced run's instructions. (Not into the spare room of `kept`: reserving it
        // would give every instance's empty log 16 KiB that stays with it.)
        let mut buf = [std::mem::MaybeUninit::<u8>::uninit(); READ_SIZE];
        // SAFETY: read(2) writes at most `READ_SIZE` bytes into `buf`, which holds that many.
        let got = unsafe { libc::read(r.as_raw_fd(), buf.as_mut_ptr().cast(), READ_SIZE) };
        let got = if got < 0 {
            Err(std::io::Error::last_os_error())
        } else {
            Ok(got as usize)
        };
        match got {
            Ok(0) => self.reader = None,
            Ok(n) => {
                // SAFETY: read(2) wrote the first `n` bytes of `buf` (n <= READ_SIZE).
                let read = unsafe { std::slice::from_raw_parts(buf.as_ptr().cast::<u8>(), n) };
                self.kept.extend_from_slice(read);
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
    let out = child.stdout.take().map(|r| File::from(OwnedFd::from(r)));
    let err = child.stderr.take().map(|r| File::from(OwnedFd::from(r)));
    supervise_pipes(child, out, err, None::<()>, how)
}

/// [`supervise`] for a child whose stdout and stderr are the write ends of `pipes` (see
/// [`pipes`]), held by `holder` (the [`std::process::Command`] that spawned it, or the write ends
/// themselves): it is dropped, closing them, once the child has exited and been reaped, and
/// the pipes are read on until every other holder (a process the child started) has closed
/// them too, or the deadline.
pub fn supervise_holding<C: Reapable, H>(
    child: &mut C,
    pipes: Pipes,
    holder: H,
    how: Supervision,
) -> std::io::Result<Finished> {
    supervise_pipes(child, Some(pipes.out), Some(pipes.err), Some(holder), how)
}

fn supervise_pipes<C: Reapable, H>(
    child: &mut C,
    out: Option<File>,
    err: Option<File>,
    mut holder: Option<H>,
    how: Supervision,
) -> std::io::Result<Finished> {
    let pid = child.pid();
    let exited = exit_notifier(pid)?;
    let mut out = Pipe {
        reader: out,
        kept: Vec::new(),
    };
    let mut err = Pipe {
        reader: err,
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
            out.read_some(fds[0].revents, how.keep_tail);
        }
        if fds[1].revents != 0 {
            err.read_some(fds[1].revents, how.keep_tail);
        }
        if fds[2].revents != 0 {
            if how.kill_group {
                kill(pid, true);
            }
            status = Some(child.reap()?);
            // The write ends the caller held: from now on a hang-up means every process
            // holding them is gone.
            drop(holder.take());
        }
    }
    let mut pipes_held = false;
    if timed_out {
        if status.is_none() {
            kill(pid, how.kill_group);
            child.reap()?;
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

    /// `script` in its own group, its stdout and stderr the write ends of [`pipes`], held by
    /// its command, supervised with [`supervise_holding`] keeping `tail` bytes.
    fn run_holding(script: &str, secs: u64, tail: Option<usize>) -> Finished {
        let (pipes, out, err) = pipes().unwrap();
        let mut c = Command::new("sh");
        c.args(["-c", script])
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err);
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        let mut child = c.spawn().unwrap();
        let how = Supervision {
            keep_tail: tail,
            ..how(secs)
        };
        supervise_holding(&mut child, pipes, c, how).unwrap()
    }

    #[test]
    fn held_pipes_end_with_the_child_and_lose_nothing() {
        let start = Instant::now();
        // More than a pipe holds (64 KiB): the child blocks until it is read, so the wait
        // must read while the write ends are held.
        let f = run_holding(
            "head -c 300000 /dev/zero | tr '\\0' a; echo e >&2; exit 4",
            30,
            None,
        );
        assert_eq!(f.status.unwrap().code(), Some(4));
        assert!(f.stdout.len() == 300_000 && f.stdout.iter().all(|b| *b == b'a'));
        assert_eq!(f.stderr, b"e\n");
        // A child that closes both early and runs on is waited for to its exit, not its
        // hang-up; a background process in its group is killed with it.
        let f = run_holding("echo x; exec >&- 2>&-; sleep 1", 30, Some(8));
        assert_eq!(
            (f.status.unwrap().code(), &f.stdout[..]),
            (Some(0), &b"x\n"[..])
        );
        let f = run_holding("sleep 30 & echo done", 20, Some(8));
        assert!(f.status.unwrap().success() && !f.pipes_held && f.stdout == b"done\n");
        assert!(
            start.elapsed() < Duration::from_secs(15),
            "{:?}",
            start.elapsed()
        );
        // A process that left the group and holds stdout keeps the pipes open to the deadline.
        let f = run_holding("setsid sleep 5 & sleep 0.5; echo held", 2, Some(8));
        assert!(f.status.unwrap().success() && f.pipes_held && f.stdout == b"held\n");
        // The deadline kills a child that runs on.
        let f = run_holding("sleep 30", 1, Some(8));
        assert!(f.status.is_none());
    }

    #[test]
    fn a_hang_up_alone_is_the_end_of_file_and_one_with_data_is_read() {
        use std::io::Write;
        let (r, w) = pipe().unwrap();
        let mut w = File::from(w);
        w.write_all(b"left").unwrap();
        drop(w);
        // Both reported: what is left is read, then the next read finds the end.
        let mut p = Pipe {
            reader: Some(r),
            kept: Vec::new(),
        };
        p.read_some(libc::POLLIN | libc::POLLHUP, None);
        assert_eq!((p.reader.is_some(), &p.kept[..]), (true, &b"left"[..]));
        p.read_some(libc::POLLHUP, None);
        assert!(p.reader.is_none());
        // A hang-up alone closes the pipe without reading it (had it read, it would have
        // kept the bytes the pipe still held).
        let (r, w) = pipe().unwrap();
        let mut w = File::from(w);
        w.write_all(b"unread").unwrap();
        drop(w);
        let mut p = Pipe {
            reader: Some(r),
            kept: Vec::new(),
        };
        p.read_some(libc::POLLHUP, None);
        assert!(p.reader.is_none() && p.kept.is_empty());
    }

    #[test]
    fn the_deadline_kills_a_child_that_runs_on() {
        let start = Instant::now();
        let f = supervise(&mut spawn("sleep 30"), how(1)).unwrap();
        assert!(f.status.is_none());
        assert!(start.elapsed() < Duration::from_secs(10));
    }
}

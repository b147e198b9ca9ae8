//! The child process of a `command` stage: its environment ([`command`]), started in a
//! process group of its own and waited for until the stage's deadline ([`run_child`], through
//! [`crate::base::child`]: no polling), its stdout and stderr kept as tails ([`Ran`]); the
//! group is killed when the child exits, at the deadline, and on Ctrl-C ([`kill_running`]).

use super::{CommandParams, FIXED_PATH, env_digest};
use crate::base::child::{Supervision, pipe_fds, supervise_holding};
use crate::base::spawn::ChildSpec;
use crate::kind::context::{StageContext, StageError};
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How much of stdout and stderr is kept.
const LOG_TAIL: usize = 16 * 1024;

/// Process groups of running commands, killed on Ctrl-C (see [`kill_running`]).
static RUNNING: Mutex<Vec<i32>> = Mutex::new(Vec::new());

/// Kills the process group of every command still running (called from the CLI's
/// interrupt handler, so that no child outlives an interrupted run).
pub fn kill_running() {
    let groups = RUNNING.lock().map(|g| g.clone()).unwrap_or_default();
    for pgid in groups {
        // SAFETY: kill(2) on a process group we created; failure (already gone) is harmless.
        unsafe {
            libc::kill(-pgid, libc::SIGKILL);
        }
    }
}

/// The child process: in `root`, an empty environment but for the fixed `PATH`, `HOME`,
/// `PIPELINE_SEED` and the variables under `env:` (each still holding the value planned),
/// its own process group. Its descriptors are set by [`run_child`].
pub(super) fn command(
    ctx: &StageContext<'_>,
    p: &CommandParams,
    root: &Path,
    program: &str,
    args: &[String],
) -> Result<ChildSpec, StageError> {
    let mut cmd = ChildSpec::new(planned_program(ctx, program));
    // `$0` / argv[0] stays the name as written.
    cmd.arg0(program)
        .args(args)
        .current_dir(root)
        .env("PATH", FIXED_PATH)
        .env("HOME", root)
        .env("PIPELINE_SEED", ctx.seed().to_string());
    for (name, want) in &p.env {
        let now = std::env::var(name).ok();
        if now.as_deref().map(env_digest) != *want {
            return Err(StageError::new(format!(
                "environment variable `{name}` changed since the plan was made; run again"
            )));
        }
        if let Some(v) = now {
            cmd.env(name, v);
        }
    }
    super::env::apply(ctx, p, &mut cmd)?;
    cmd.own_process_group();
    Ok(cmd)
}

/// The child's stdin: `/dev/null`, opened once per process and given to every child.
fn dev_null() -> std::io::Result<std::os::fd::RawFd> {
    use std::os::fd::AsRawFd;
    static DEV_NULL: std::sync::OnceLock<Option<std::fs::File>> = std::sync::OnceLock::new();
    DEV_NULL
        .get_or_init(|| std::fs::File::open("/dev/null").ok())
        .as_ref()
        .map(|f| f.as_raw_fd())
        .ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::NotFound, "/dev/null cannot be opened")
        })
}

/// The file a bare program name (`sh`, `python3`) runs: the one the plan found on the
/// child's `PATH` and hashed as the [`PROGRAM_INPUT`](super::PROGRAM_INPUT) input. Naming it
/// by its path runs the same file the child's own `PATH` search would, without that search
/// (a `stat` per directory before it). A name with a `/` is left as written (it is relative to the scratch
/// directory, which holds the stage's copy of the script).
fn planned_program<'a>(ctx: &'a StageContext<'_>, program: &'a str) -> &'a str {
    if program.contains('/') {
        return program;
    }
    match ctx.input_source(super::PROGRAM_INPUT) {
        Some(planned)
            if Path::new(planned).is_absolute()
                && Path::new(planned).file_name() == Some(std::ffi::OsStr::new(program))
                && crate::base::spawn::is_executable_file(Path::new(planned)) =>
        {
            planned
        }
        _ => program,
    }
}

/// How a child ended: its status (None: killed at its timeout) and the tails of its output.
pub(super) struct Ran {
    pub status: Option<std::process::ExitStatus>,
    pub stdout: Vec<u8>,
    pub stderr: Vec<u8>,
    /// It exited, but a process that left its group held stdout or stderr to the deadline.
    pub pipes_held: bool,
}

impl Ran {
    /// `stderr ends: ...` (its last lines), for messages.
    pub fn tail(&self) -> String {
        let t = tail_text(&self.stderr, 12);
        if t.trim().is_empty() {
            String::from("(stderr empty)")
        } else {
            format!("stderr ends:\n{t}")
        }
    }

    /// An error unless the child exited with status 0.
    pub fn check(&self, program: &str, timeout: Duration) -> Result<(), StageError> {
        let Some(status) = self.status else {
            return Err(StageError::new(format!(
                "`{program}` ran past its timeout of {:.0} s and was killed; {}",
                timeout.as_secs_f64(),
                self.tail()
            )));
        };
        if self.pipes_held {
            return Err(StageError::new(format!(
                "`{program}` exited, but a process it started outside its process group still held its stdout or stderr at the timeout of {:.0} s",
                timeout.as_secs_f64()
            )));
        }
        if status.success() {
            return Ok(());
        }
        use std::os::unix::process::ExitStatusExt;
        let how = match (status.code(), status.signal()) {
            (Some(c), _) => format!("exited with status {c}"),
            (None, Some(s)) => format!("was killed by signal {s}"),
            _ => "failed".to_string(),
        };
        Err(StageError::new(format!(
            "`{program}` {how}; {}",
            self.tail()
        )))
    }
}

/// Starts the child and waits for it (blocking, no polling) until `deadline`, reading its
/// stdout and stderr as they fill; its process group is killed when it exits, at the
/// deadline and on Ctrl-C (through [`RUNNING`]), so no process it started outlives it.
/// The pipes are made here and their write ends held until the child has exited (see
/// [`crate::base::child::supervise_holding`]): its exit wakes the wait once.
pub(super) fn run_child(
    cmd: ChildSpec,
    program: &str,
    deadline: Instant,
) -> Result<Ran, StageError> {
    let cannot_start = |e: std::io::Error| {
        StageError::new(format!(
            "cannot start `{program}`: {e} (PATH is {FIXED_PATH})"
        ))
    };
    use std::os::fd::AsRawFd;
    let (pipes, stdout, stderr) = pipe_fds().map_err(cannot_start)?;
    let stdin = dev_null().map_err(cannot_start)?;
    let mut child = cmd
        .spawn(stdin, stdout.as_raw_fd(), stderr.as_raw_fd())
        .map_err(cannot_start)?;
    let pgid = child.id() as i32;
    if let Ok(mut g) = RUNNING.lock() {
        g.push(pgid);
    }
    let how = Supervision {
        deadline,
        keep_tail: Some(LOG_TAIL),
        kill_group: true,
    };
    let finished = supervise_holding(&mut child, pipes, (stdout, stderr), how);
    if let Ok(mut g) = RUNNING.lock() {
        g.retain(|x| *x != pgid);
    }
    let f = finished.map_err(|e| StageError::new(format!("waiting for `{program}`: {e}")))?;
    Ok(Ran {
        status: f.status,
        stdout: f.stdout,
        stderr: f.stderr,
        pipes_held: f.pipes_held,
    })
}

fn tail_text(b: &[u8], lines: usize) -> String {
    let s = String::from_utf8_lossy(b);
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

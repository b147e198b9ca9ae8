//! The SLURM client commands the SLURM executor drives (`sinfo`, `sbatch`, `squeue`,
//! `sacct`, `scancel`), run through `std::process` with a time limit, and the parsing of
//! what they print. There is no scheduler here: SLURM decides where and when jobs run.

use crate::base::child::{Supervision, supervise};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A SLURM command that could not be run or that refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SlurmError {
    #[error(
        "`{command}` is not installed here ({reason}); --executor slurm needs the SLURM client \
         commands (sinfo, sbatch, squeue, sacct, scancel) on PATH, on a machine that can reach \
         the cluster's controller"
    )]
    Missing { command: String, reason: String },
    #[error("`{command}` did not answer within {seconds} s; is the SLURM controller up?")]
    Timeout { command: String, seconds: u64 },
    #[error("`{command}` failed: {message}")]
    Failed { command: String, message: String },
}

/// What a finished command printed.
struct Output {
    ok: bool,
    stdout: String,
    stderr: String,
}

/// Runs `program args` with a time limit, reading both pipes while it runs (waiting for it
/// blocks: no polling, see [`crate::base::child`]).
fn run(program: &str, args: &[String], limit: Duration) -> Result<Output, SlurmError> {
    let mut child = Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| SlurmError::Missing {
            command: program.to_string(),
            reason: e.to_string(),
        })?;
    let how = Supervision {
        deadline: Instant::now() + limit,
        keep_tail: None,
        kill_group: false,
    };
    let f = supervise(&mut child, how).map_err(|e| SlurmError::Failed {
        command: program.to_string(),
        message: e.to_string(),
    })?;
    let Some(status) = f.status.filter(|_| !f.pipes_held) else {
        return Err(SlurmError::Timeout {
            command: program.to_string(),
            seconds: limit.as_secs(),
        });
    };
    Ok(Output {
        ok: status.success(),
        stdout: String::from_utf8_lossy(&f.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&f.stderr).into_owned(),
    })
}

fn failed(program: &str, out: &Output) -> SlurmError {
    let message = out.stderr.trim();
    SlurmError::Failed {
        command: program.to_string(),
        message: if message.is_empty() {
            "it exited with an error and printed nothing".into()
        } else {
            message.to_string()
        },
    }
}

const QUICK: Duration = Duration::from_secs(30);

/// A partition as `sinfo` lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Partition {
    pub name: String,
    pub default: bool,
    pub cpus: usize,
    pub up: bool,
}

/// The cluster's partitions (`sinfo`); an error means no reachable controller.
pub fn partitions() -> Result<Vec<Partition>, SlurmError> {
    let args = ["-h", "-o", "%P|%C|%a"].map(String::from);
    let out = run("sinfo", &args, QUICK)?;
    if !out.ok {
        return Err(failed("sinfo", &out));
    }
    Ok(parse_partitions(&out.stdout))
}

/// Parses `sinfo -h -o '%P|%C|%a'` (`debug*|0/2/0/2|up`); a partition listed on several
/// lines (nodes in different states) adds up.
pub fn parse_partitions(text: &str) -> Vec<Partition> {
    let mut out: Vec<Partition> = Vec::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        let [name, cpus, avail] = f.as_slice() else {
            continue;
        };
        let default = name.ends_with('*');
        let name = name.trim_end_matches('*').to_string();
        let cpus = cpus
            .rsplit('/')
            .next()
            .and_then(|t| t.parse().ok())
            .unwrap_or(0);
        match out.iter_mut().find(|p| p.name == name) {
            Some(p) => p.cpus += cpus,
            None => out.push(Partition {
                name,
                default,
                cpus,
                up: *avail == "up",
            }),
        }
    }
    out
}

/// Submits a batch script with `options` (`--time=10`, ...); returns the job id.
pub fn sbatch(options: &[String], script: &Path) -> Result<String, SlurmError> {
    let mut args = vec!["--parsable".to_string()];
    args.extend(options.iter().cloned());
    args.push(script.display().to_string());
    let out = run("sbatch", &args, Duration::from_secs(120))?;
    if !out.ok {
        return Err(failed("sbatch", &out));
    }
    // `--parsable` prints "id" or "id;cluster".
    let id = out
        .stdout
        .trim()
        .split(';')
        .next()
        .unwrap_or("")
        .to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(SlurmError::Failed {
            command: "sbatch".into(),
            message: format!("printed `{}` instead of a job id", out.stdout.trim()),
        });
    }
    Ok(id)
}

/// A job's state as SLURM names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobState {
    Pending,
    Running,
    /// Running, or otherwise not finished (COMPLETING, CONFIGURING, SUSPENDED, REQUEUED, ...).
    Active(String),
    Completed,
    /// FAILED, TIMEOUT, CANCELLED, OUT_OF_MEMORY, NODE_FAIL, PREEMPTED, BOOT_FAIL, DEADLINE, ...
    Ended(String),
}

impl JobState {
    /// From a state as printed by squeue (`TIMEOUT`) or sacct (`CANCELLED by 0`).
    pub fn parse(s: &str) -> JobState {
        let word = s
            .split_whitespace()
            .next()
            .unwrap_or("")
            .trim_end_matches('+');
        match word {
            "PENDING" => JobState::Pending,
            "RUNNING" => JobState::Running,
            "COMPLETED" => JobState::Completed,
            "FAILED" | "TIMEOUT" | "CANCELLED" | "OUT_OF_MEMORY" | "NODE_FAIL" | "PREEMPTED"
            | "BOOT_FAIL" | "DEADLINE" | "SPECIAL_EXIT" | "REVOKED" => {
                JobState::Ended(word.to_string())
            }
            other => JobState::Active(other.to_string()),
        }
    }
    pub fn is_finished(&self) -> bool {
        matches!(self, JobState::Completed | JobState::Ended(_))
    }
    pub fn name(&self) -> &str {
        match self {
            JobState::Pending => "PENDING",
            JobState::Running => "RUNNING",
            JobState::Completed => "COMPLETED",
            JobState::Active(s) | JobState::Ended(s) => s,
        }
    }
}

/// What the coordinator knows of one job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobInfo {
    pub state: JobState,
    /// The node(s) it ran on, if known.
    pub nodes: String,
    /// "exit:signal" as sacct prints it, if known.
    pub exit_code: Option<String>,
}

/// `squeue -h -t all -j IDS -o FORMAT`: its lines for the jobs among `ids` that the
/// controller still knows (empty when it knows none of them).
fn squeue_lines(ids: &[String], format: &str) -> Result<String, SlurmError> {
    if ids.is_empty() {
        return Ok(String::new());
    }
    let args = vec![
        "-h".to_string(),
        "-t".into(),
        "all".into(),
        "-j".into(),
        ids.join(","),
        "-o".into(),
        format.into(),
    ];
    let out = run("squeue", &args, QUICK)?;
    if !out.ok {
        // Every id forgotten: squeue refuses the list ("Invalid job id specified").
        if out.stderr.contains("Invalid job id") {
            return Ok(String::new());
        }
        return Err(failed("squeue", &out));
    }
    Ok(out.stdout)
}

/// The jobs among `ids` that the controller still knows (`squeue`, which keeps finished jobs
/// for MinJobAge, 300 s by default). Jobs it has forgotten are absent from the map.
pub fn squeue(ids: &[String]) -> Result<BTreeMap<String, JobInfo>, SlurmError> {
    Ok(parse_job_lines(&squeue_lines(ids, "%i|%T|%N")?, false))
}

/// The state and working directory of the jobs among `ids` that the controller knows (for
/// telling our own jobs from others that reuse an id after the controller lost its state).
pub fn squeue_workdirs(ids: &[String]) -> Result<BTreeMap<String, (JobState, String)>, SlurmError> {
    Ok(squeue_lines(ids, "%i|%T|%Z")?
        .lines()
        .filter_map(|l| {
            let mut f = l.trim().splitn(3, '|');
            let (id, state, dir) = (f.next()?, f.next()?, f.next()?);
            Some((id.to_string(), (JobState::parse(state), dir.to_string())))
        })
        .collect())
}

/// Accounting records of `ids` (`sacct`); empty when accounting is not configured.
pub fn sacct(ids: &[String]) -> Result<BTreeMap<String, JobInfo>, SlurmError> {
    if ids.is_empty() {
        return Ok(BTreeMap::new());
    }
    let args = vec![
        "-n".to_string(),
        "-P".into(),
        "-X".into(),
        "-j".into(),
        ids.join(","),
        "-o".into(),
        "JobID,State,NodeList,ExitCode".into(),
    ];
    let out = run("sacct", &args, QUICK)?;
    if !out.ok {
        return Err(failed("sacct", &out));
    }
    Ok(parse_job_lines(&out.stdout, true))
}

/// Parses `id|state|nodes[|exit]` lines.
pub fn parse_job_lines(text: &str, with_exit: bool) -> BTreeMap<String, JobInfo> {
    let mut out = BTreeMap::new();
    for line in text.lines() {
        let f: Vec<&str> = line.trim().split('|').collect();
        if f.len() < 3 || f[0].is_empty() {
            continue;
        }
        out.insert(
            f[0].to_string(),
            JobInfo {
                state: JobState::parse(f[1]),
                nodes: f[2].to_string(),
                exit_code: with_exit.then(|| f.get(3).map(|s| s.to_string())).flatten(),
            },
        );
    }
    out
}

/// Cancels jobs (`scancel`); jobs that already ended are not an error.
pub fn scancel(ids: &[String]) -> Result<(), SlurmError> {
    if ids.is_empty() {
        return Ok(());
    }
    let out = run("scancel", ids, QUICK)?;
    if !out.ok && !out.stderr.contains("already completing or completed") {
        return Err(failed("scancel", &out));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinfo_partitions_add_up_and_mark_the_default() {
        let p = parse_partitions(
            "debug*|0/2/0/2|up\nbig|4/0/0/4|up\nbig|0/8/0/8|up\nold|0/0/1/1|down\n",
        );
        assert_eq!(p.len(), 3);
        assert!(p[0].default && p[0].cpus == 2 && p[0].up);
        assert_eq!(p[1].cpus, 12);
        assert!(!p[2].up && !p[2].default);
    }

    #[test]
    fn states_from_squeue_and_sacct() {
        assert_eq!(
            JobState::parse("CANCELLED by 0"),
            JobState::Ended("CANCELLED".into())
        );
        assert_eq!(
            JobState::parse("TIMEOUT"),
            JobState::Ended("TIMEOUT".into())
        );
        assert_eq!(
            JobState::parse("OUT_OF_MEMORY"),
            JobState::Ended("OUT_OF_MEMORY".into())
        );
        assert_eq!(
            JobState::parse("COMPLETING"),
            JobState::Active("COMPLETING".into())
        );
        assert!(!JobState::parse("COMPLETING").is_finished());
        assert!(JobState::parse("COMPLETED").is_finished());
        assert!(JobState::parse("NODE_FAIL").is_finished());
        assert_eq!(JobState::parse("PENDING"), JobState::Pending);
    }

    #[test]
    fn job_lines() {
        let m = parse_job_lines("12|TIMEOUT|vm|0:15\n13|RUNNING|vm\n\n", true);
        assert_eq!(m["12"].state.name(), "TIMEOUT");
        assert_eq!(m["12"].exit_code.as_deref(), Some("0:15"));
        assert_eq!(m["13"].state, JobState::Running);
        assert_eq!(m["13"].exit_code, None);
    }

    #[test]
    fn a_missing_command_says_what_is_needed() {
        let e = run("pipeline-no-such-command", &[], QUICK).err().unwrap();
        assert!(
            e.to_string().contains("needs the SLURM client commands"),
            "{e}"
        );
    }
}

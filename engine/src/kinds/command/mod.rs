//! The `command` kind: any program as a stage.
//!
//! ```yaml
//! fig9_python:
//!   uses: command
//!   run: python3 scripts/plot_fig9.py {inputs.csv} {outputs.plot}
//!   inputs: {csv: fig9.csv, script: scripts/plot_fig9.py}
//!   outputs: {plot: fig9_alt.png}
//!   params: {timeout: 60s, env: [MPLBACKEND]}
//! ```
//!
//! The stage declares its own inputs and outputs; the plan (through this kind's planning
//! hook, [`planning`]) turns `run`, `shell` and `outputs` into params (so they are part of
//! the cache key and the lock), resolves the program on a fixed `PATH` and hashes it as an
//! implicit file input (`program`), and replaces the names listed under `env:` by digests of
//! their values (the values never reach the lock).
//!
//! A run happens in a fresh scratch directory that holds only the declared inputs, as
//! read-only copies: a file input at its path as written (when it is a relative path inside
//! the workspace; also a plain name such as `train.py`) or under `inputs/NAME/`, a stage's
//! output under `inputs/NAME/FILE`. Outputs
//! are read from `outputs/FILE`; a missing one, or any other file under `outputs/`, fails the
//! stage naming it. The command line is split into arguments before substitution, so a value
//! cannot inject arguments or shell syntax; `shell: true` runs it with `sh -c`, each
//! substituted value single-quoted. Placeholders: `{inputs.NAME}` (several items give several
//! arguments), `{outputs.NAME}`, `{params.NAME}`, `{seed}`; `{{` and `}}` are braces. The
//! environment is empty but for `PATH` (fixed), `HOME` (the scratch directory),
//! `PIPELINE_SEED` (the derived seed) and the variables listed under `env:`. stdout and
//! stderr are kept (their last 16 KiB) in the run record, and their tail is shown when the
//! command exits non-zero, is killed by a signal or runs past `timeout`; the child runs in
//! its own process group, which is killed on timeout and on Ctrl-C.
//!
//! Beyond that: `params: {metrics: OUTPUT}` makes an output's JSON numbers the stage's
//! metrics ([`metrics`]); an output declared `NAME/` is a directory and a directory or glob
//! input is unpacked as one ([`tree`]); `venv: PATH` runs in a Python environment whose
//! packages enter the key, and `pass_env: [VAR]` passes variables outside it ([`env`]).

pub mod env;
pub mod metrics;
pub mod planning;
pub mod remote_kind;
pub mod tree;
pub mod words;

use crate::base::canonical::Digest;
use crate::kind::context::{StageContext, StageError};
use crate::kind::planning::PlanHook;
use crate::kind::{InputSpec, OutputSpec, ParamError, StageKind};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Component, Path};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use words::{Bindings, split_words};

/// The kind name.
pub const NAME: &str = "command";

/// The `PATH` a command sees, and where its program is looked up.
pub const FIXED_PATH: &str = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin";

/// The implicit input holding the program's bytes (so that a new interpreter reruns).
pub const PROGRAM_INPUT: &str = "program";

/// How much of stdout and stderr is kept.
const LOG_TAIL: usize = 16 * 1024;

/// The params a `command` instance runs with (after the plan has added `run`, `shell`,
/// `outputs` and the digests of `env`).
#[derive(Debug, Clone, Deserialize)]
pub struct CommandParams {
    pub run: String,
    #[serde(default)]
    pub shell: bool,
    /// Output name → file name under `outputs/`.
    pub outputs: BTreeMap<String, String>,
    /// Seconds, or a duration like `90s`, `5m`, `1h` (default 10 minutes).
    #[serde(default)]
    pub timeout: Option<Value>,
    /// Variable name → digest of its value when planned (null: unset).
    #[serde(default)]
    pub env: BTreeMap<String, Option<String>>,
    /// The output whose JSON object of numbers becomes the stage's metrics
    /// ([`metrics`]).
    #[serde(default)]
    pub metrics: Option<String>,
    /// The Python environment the command runs in, with the digest of its installed
    /// distributions when planned ([`env`]).
    #[serde(default)]
    pub venv: Option<env::VenvParam>,
    /// Variables passed through as they are; their values never enter the key ([`env`]).
    #[serde(default)]
    pub pass_env: Vec<String>,
    /// Anything else, for `{params.NAME}`.
    #[serde(flatten)]
    pub rest: BTreeMap<String, Value>,
}

/// Parses a timeout: a number of seconds, or `N`, `Ns`, `Nm`, `Nh`.
pub fn parse_timeout(v: &Value) -> Result<Duration, String> {
    let secs = match v {
        Value::Number(n) => n.as_f64().unwrap_or(-1.0),
        Value::String(s) => {
            let s = s.trim();
            let (num, mul) = if let Some(x) = s.strip_suffix("ms") {
                (x, 0.001)
            } else if let Some(x) = s.strip_suffix('s') {
                (x, 1.0)
            } else if let Some(x) = s.strip_suffix('m') {
                (x, 60.0)
            } else if let Some(x) = s.strip_suffix('h') {
                (x, 3600.0)
            } else {
                (s, 1.0)
            };
            num.trim().parse::<f64>().map(|n| n * mul).unwrap_or(-1.0)
        }
        _ => -1.0,
    };
    if !(secs > 0.0 && secs.is_finite()) {
        return Err(format!(
            "timeout {v}: expected seconds or a duration like 90s, 5m, 1h"
        ));
    }
    Ok(Duration::from_secs_f64(secs))
}

/// The digest recorded for an environment variable's value.
pub fn env_digest(value: &str) -> String {
    Digest::of(value.as_bytes()).hex()[..16].to_string()
}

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

/// A stage kind whose inputs and outputs are declared by one stage of the pipeline file.
pub struct CommandKind {
    inputs: &'static [InputSpec],
    outputs: &'static [OutputSpec],
}

/// One kind per distinct (inputs, outputs) declaration; leaked once, since `StageKind`
/// hands out `'static` specs and plans are built a few times per process.
static INTERNED: Mutex<Vec<(String, &'static CommandKind)>> = Mutex::new(Vec::new());

fn intern_str(s: &str) -> &'static str {
    static STRS: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut g = STRS.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(x) = g.iter().find(|x| **x == s) {
        return x;
    }
    let x: &'static str = Box::leak(s.to_string().into_boxed_str());
    g.push(x);
    x
}

impl CommandKind {
    /// The kind for a stage declaring `inputs` (names, whether each is a list) and `outputs`
    /// (name → file name). The engine's `metrics` output is appended, as for every
    /// registered kind.
    pub fn for_stage(
        inputs: &[(String, bool)],
        outputs: &BTreeMap<String, String>,
    ) -> &'static CommandKind {
        let key = format!("{inputs:?}|{outputs:?}");
        let mut g = INTERNED.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, k)) = g.iter().find(|(k, _)| *k == key) {
            return k;
        }
        let mut ins: Vec<InputSpec> = inputs
            .iter()
            .map(|(n, many)| InputSpec {
                name: intern_str(n),
                many: *many,
                optional: false,
                program: false,
                doc: "declared by the stage",
            })
            .collect();
        ins.push(
            InputSpec::optional(
                PROGRAM_INPUT,
                "the program run (resolved on the fixed PATH), hashed so a new interpreter reruns",
            )
            .as_program(),
        );
        ins.push(
            InputSpec::optional(
                env::VENV_INPUT,
                "the interpreter of `venv:` (its bin/python), hashed so a new interpreter reruns",
            )
            .as_program(),
        );
        let mut outs: Vec<OutputSpec> = outputs
            .iter()
            .map(|(n, f)| {
                OutputSpec::published(intern_str(n), intern_str(f), "declared by the stage")
            })
            .collect();
        outs.push(crate::kind::METRICS_OUTPUT);
        let k: &'static CommandKind = Box::leak(Box::new(CommandKind {
            inputs: Box::leak(ins.into_boxed_slice()),
            outputs: Box::leak(outs.into_boxed_slice()),
        }));
        g.push((key, k));
        k
    }
}

/// The kind registered under `command` (no declared inputs or outputs): `pipeline kinds`
/// lists it, and the plan replaces it per stage with [`CommandKind::for_stage`].
pub fn registered() -> Box<dyn StageKind> {
    Box::new(CommandKind {
        inputs: &[],
        outputs: &[],
    })
}

/// Whether `p` is a relative path that stays inside its directory.
fn inside(p: &str) -> bool {
    let path = Path::new(p);
    !p.is_empty()
        && path.is_relative()
        && path
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Reads a pipe to its end, keeping the last [`LOG_TAIL`] bytes.
fn drain(mut r: impl Read) -> Vec<u8> {
    let mut tail: Vec<u8> = Vec::new();
    let mut buf = [0u8; 8192];
    while let Ok(n) = r.read(&mut buf) {
        if n == 0 {
            break;
        }
        tail.extend_from_slice(&buf[..n]);
        if tail.len() > 2 * LOG_TAIL {
            tail.drain(..tail.len() - LOG_TAIL);
        }
    }
    if tail.len() > LOG_TAIL {
        tail.drain(..tail.len() - LOG_TAIL);
    }
    tail
}

fn tail_text(b: &[u8], lines: usize) -> String {
    let s = String::from_utf8_lossy(b);
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

fn write_read_only(path: &Path, bytes: &[u8]) -> Result<(), StageError> {
    use std::os::unix::fs::PermissionsExt;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)
            .map_err(|e| StageError::new(format!("scratch {}: {e}", d.display())))?;
    }
    std::fs::write(path, bytes)
        .map_err(|e| StageError::new(format!("scratch {}: {e}", path.display())))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o444))
        .map_err(|e| StageError::new(format!("scratch {}: {e}", path.display())))
}

/// Every file under `dir`, as paths relative to it.
fn files_under(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(r) = p.strip_prefix(dir) {
                out.push(r.display().to_string());
            }
        }
    }
    out.sort();
    out
}

impl StageKind for CommandKind {
    fn name(&self) -> &'static str {
        NAME
    }
    fn version(&self) -> u32 {
        1
    }
    fn doc(&self) -> &'static str {
        "any program: `run:` with {inputs.X} {outputs.Y} {params.Z} {seed}, in a scratch directory holding only the declared inputs; `outputs:` declares what it writes under outputs/"
    }
    fn inputs(&self) -> &'static [InputSpec] {
        self.inputs
    }
    fn outputs(&self) -> &'static [OutputSpec] {
        self.outputs
    }
    fn code(&self) -> &'static [(&'static str, &'static str)] {
        // How programs are planned and run (scratch layout, placeholders, environment) is
        // this folder; the program and its scripts are inputs.
        crate::kinds::code::COMMAND
    }
    fn planning(&self) -> Option<&dyn PlanHook> {
        Some(&planning::CommandPlanning)
    }
    fn check_params(&self, params: &Value) -> Result<(), ParamError> {
        let p: CommandParams = crate::kind::decode_params(params)?;
        if let Some(t) = &p.timeout {
            parse_timeout(t).map_err(|m| ParamError::new("timeout", m))?;
        }
        split_words(&p.run).map_err(|m| ParamError::new("run", m))?;
        for (n, f) in &p.outputs {
            if !crate::base::names::is_plain_file_name(tree::file_of(f)) {
                return Err(ParamError::new(
                    format!("outputs.{n}"),
                    format!(
                        "`{f}` must be a plain file name (no `/`, `..`), or `NAME/` for a directory"
                    ),
                ));
            }
        }
        env::check_params(&p)
    }

    fn run(&self, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let p: CommandParams = crate::kind::decode_params(ctx.params())
            .map_err(|e| StageError::new(format!("bad params: {e}")))?;
        let timeout = match &p.timeout {
            Some(t) => parse_timeout(t).map_err(StageError::new)?,
            None => Duration::from_secs(600),
        };
        let scratch = tempfile::Builder::new()
            .prefix("pipeline-command-")
            .tempdir()
            .map_err(|e| StageError::new(format!("cannot create a scratch directory: {e}")))?;
        let _registered = crate::base::scratch::register(scratch.path());
        let root = scratch.path();
        let b = Bindings {
            inputs: self.place_inputs(ctx, root)?,
            outputs: output_paths(&p, root)?,
            params: p.rest.clone(),
            seed: ctx.seed(),
        };
        let (program, args) = if p.shell {
            let script = b.shell_script(&p.run).map_err(StageError::new)?;
            ("sh".to_string(), vec!["-c".to_string(), script])
        } else {
            let mut argv = b.argv(&p.run).map_err(StageError::new)?;
            let program = argv.remove(0);
            (program, argv)
        };
        let cmd = command(ctx, &p, root, &program, &args)?;
        let ran = run_child(cmd, &program, timeout)?;
        ctx.log(format!(
            "$ {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            std::iter::once(program.as_str())
                .chain(args.iter().map(String::as_str))
                .collect::<Vec<_>>()
                .join(" "),
            String::from_utf8_lossy(&ran.stdout),
            String::from_utf8_lossy(&ran.stderr)
        ));
        ran.check(&program, timeout)?;
        collect_outputs(ctx, &p, root, &program, &ran)?;
        record_metrics(ctx, &p, root)
    }
}

impl CommandKind {
    /// Writes each declared input's items into the scratch directory `root`, read-only,
    /// where the placeholders say: a file input at its path as written (a relative path
    /// inside the workspace), anything else under `inputs/NAME/`. Returns each input's
    /// paths, relative to `root`.
    fn place_inputs(
        &self,
        ctx: &StageContext<'_>,
        root: &Path,
    ) -> Result<BTreeMap<String, Vec<String>>, StageError> {
        let mut inputs: BTreeMap<String, Vec<String>> = BTreeMap::new();
        for spec in self.inputs.iter().filter(|s| !s.program) {
            let source = ctx.input_source(spec.name).unwrap_or("").to_string();
            let names = ctx.input_names(spec.name);
            let items = ctx.inputs(spec.name)?;
            let mut paths = Vec::new();
            for (i, bytes) in items.iter().enumerate() {
                let is_tree = crate::base::tree::is_tree(bytes);
                let at = if is_tree {
                    tree::tree_source_path(&source)
                } else {
                    source.clone()
                };
                // A file input keeps its path as written: with a `/`, or a plain name (a file
                // input's item is named after the file, a stage output's after its declared
                // file, never `STAGE.OUTPUT`).
                let file_like = at.contains('/') || names.get(i) == Some(&at);
                let rel = if items.len() == 1 && file_like && inside(at.trim_end_matches('/')) {
                    at
                } else {
                    let file = names.get(i).cloned().unwrap_or_else(|| format!("item{i}"));
                    if items.len() == 1 {
                        format!("inputs/{}/{file}", spec.name)
                    } else {
                        format!("inputs/{}/{i:04}-{file}", spec.name)
                    }
                };
                if is_tree {
                    tree::place_tree(bytes, &root.join(&rel))?;
                } else {
                    write_read_only(&root.join(&rel), bytes)?;
                }
                paths.push(rel);
            }
            inputs.insert(spec.name.to_string(), paths);
        }
        Ok(inputs)
    }
}

/// `outputs/` made in the scratch directory, and each output's path under it.
fn output_paths(p: &CommandParams, root: &Path) -> Result<BTreeMap<String, String>, StageError> {
    std::fs::create_dir_all(root.join("outputs"))
        .map_err(|e| StageError::new(format!("scratch outputs/: {e}")))?;
    Ok(p.outputs
        .iter()
        .map(|(n, f)| (n.clone(), format!("outputs/{f}")))
        .collect())
}

/// The child process: in `root`, an empty environment but for the fixed `PATH`, `HOME`,
/// `PIPELINE_SEED` and the variables under `env:` (each still holding the value planned),
/// its own process group.
fn command(
    ctx: &StageContext<'_>,
    p: &CommandParams,
    root: &Path,
    program: &str,
    args: &[String],
) -> Result<std::process::Command, StageError> {
    let mut cmd = std::process::Command::new(program);
    cmd.args(args)
        .current_dir(root)
        .env_clear()
        .env("PATH", FIXED_PATH)
        .env("HOME", root)
        .env("PIPELINE_SEED", ctx.seed().to_string())
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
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
    env::apply(ctx, p, &mut cmd)?;
    std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
    Ok(cmd)
}

/// How a child ended: its status (None: killed at its timeout) and the tails of its output.
struct Ran {
    status: Option<std::process::ExitStatus>,
    stdout: Vec<u8>,
    stderr: Vec<u8>,
}

impl Ran {
    /// `stderr ends: ...` (its last lines), for messages.
    fn tail(&self) -> String {
        let t = tail_text(&self.stderr, 12);
        if t.trim().is_empty() {
            String::from("(stderr empty)")
        } else {
            format!("stderr ends:\n{t}")
        }
    }

    /// An error unless the child exited with status 0.
    fn check(&self, program: &str, timeout: Duration) -> Result<(), StageError> {
        let Some(status) = self.status else {
            return Err(StageError::new(format!(
                "`{program}` ran past its timeout of {:.0} s and was killed; {}",
                timeout.as_secs_f64(),
                self.tail()
            )));
        };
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

/// Starts the child and waits for it, killing its process group at `timeout` (and on
/// Ctrl-C, through [`RUNNING`]); its stdout and stderr are drained on threads of their own.
fn run_child(
    mut cmd: std::process::Command,
    program: &str,
    timeout: Duration,
) -> Result<Ran, StageError> {
    let start = Instant::now();
    let mut child = cmd.spawn().map_err(|e| {
        StageError::new(format!(
            "cannot start `{program}`: {e} (PATH is {FIXED_PATH})"
        ))
    })?;
    let pgid = child.id() as i32;
    if let Ok(mut g) = RUNNING.lock() {
        g.push(pgid);
    }
    let out = child
        .stdout
        .take()
        .map(|o| std::thread::spawn(move || drain(o)));
    let err = child
        .stderr
        .take()
        .map(|e| std::thread::spawn(move || drain(e)));
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if start.elapsed() >= timeout => {
                // SAFETY: kill(2) on the process group created for this child.
                unsafe {
                    libc::kill(-pgid, libc::SIGKILL);
                }
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => {
                if let Ok(mut g) = RUNNING.lock() {
                    g.retain(|x| *x != pgid);
                }
                return Err(StageError::new(format!("waiting for `{program}`: {e}")));
            }
        }
    };
    if let Ok(mut g) = RUNNING.lock() {
        g.retain(|x| *x != pgid);
    }
    Ok(Ran {
        status,
        stdout: out.and_then(|h| h.join().ok()).unwrap_or_default(),
        stderr: err.and_then(|h| h.join().ok()).unwrap_or_default(),
    })
}

/// Records the numbers of the output named by `metrics:` as the stage's metrics.
fn record_metrics(
    ctx: &mut StageContext<'_>,
    p: &CommandParams,
    root: &Path,
) -> Result<(), StageError> {
    let Some(name) = &p.metrics else {
        return Ok(());
    };
    let file = p.outputs.get(name).map(String::as_str).unwrap_or_default();
    let bytes = std::fs::read(root.join("outputs").join(file))
        .map_err(|e| StageError::new(format!("metrics file outputs/{file}: {e}")))?;
    for (k, v) in metrics::parse_metrics(file, &bytes).map_err(StageError::new)? {
        ctx.metric(&k, v);
    }
    Ok(())
}

/// Reads each declared output from `outputs/`; any other file there fails the stage.
fn collect_outputs(
    ctx: &mut StageContext<'_>,
    p: &CommandParams,
    root: &Path,
    program: &str,
    ran: &Ran,
) -> Result<(), StageError> {
    let declared: Vec<&String> = p.outputs.values().collect();
    let extra: Vec<String> = files_under(&root.join("outputs"))
        .into_iter()
        .filter(|f| !tree::is_declared(f, &declared))
        .collect();
    if !extra.is_empty() {
        return Err(StageError::new(format!(
            "`{program}` wrote undeclared output{} under outputs/: {} (declared: {}); declare {} under `outputs:` or write elsewhere",
            if extra.len() > 1 { "s" } else { "" },
            extra.join(", "),
            declared
                .iter()
                .map(|d| d.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            if extra.len() > 1 { "them" } else { "it" }
        )));
    }
    for (name, file) in &p.outputs {
        let path = root.join("outputs").join(tree::file_of(file));
        let bytes = tree::read_output(&path, file)?.ok_or_else(|| {
            StageError::new(format!(
                "`{program}` did not write declared output `{name}` (outputs/{file}); {}",
                ran.tail()
            ))
        })?;
        ctx.output(name, bytes)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn timeouts() {
        assert_eq!(parse_timeout(&json!(60)).unwrap(), Duration::from_secs(60));
        assert_eq!(
            parse_timeout(&json!("90s")).unwrap(),
            Duration::from_secs(90)
        );
        assert_eq!(
            parse_timeout(&json!("2m")).unwrap(),
            Duration::from_secs(120)
        );
        assert!(parse_timeout(&json!("soon")).is_err());
        assert!(parse_timeout(&json!(0)).is_err());
    }
}

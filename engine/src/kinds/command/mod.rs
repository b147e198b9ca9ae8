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
//! A run happens in a scratch directory that holds only the declared inputs (a fresh one, or
//! the worker's, emptied but for input files the stage before left intact: see
//! [`crate::base::scratch`]), as
//! read-only copies: a file input at its path as written (when it is a relative path inside
//! the workspace; also a plain name such as `train.py`) or under `inputs/NAME/`, a stage's
//! output under `inputs/NAME/FILE`. Outputs
//! are read from `outputs/FILE`; a missing one, or any other file under `outputs/`, fails the
//! stage naming it. The command line is split into arguments before substitution, so a value
//! cannot inject arguments or shell syntax; `shell: true` runs it with `sh -c`, each value
//! passed as a positional parameter (`"$1"`; a placeholder inside `'…'` is refused). Placeholders: `{inputs.NAME}` (several items give several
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

mod collect;
pub mod env;
pub mod metrics;
mod params;
pub mod planning;
mod process;
pub mod remote_kind;
mod scratch;
pub mod tree;
pub mod words;

pub use params::{CommandParams, env_digest, parse_timeout};
pub use process::kill_running;

use crate::kind::context::{StageContext, StageError};
use crate::kind::planning::PlanHook;
use crate::kind::{InputSpec, OutputSpec, ParamError, StageKind};
use serde_json::Value;
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};
use words::{Bindings, split_words};

/// The kind name.
pub const NAME: &str = "command";

/// The `PATH` a command sees, and where its program is looked up.
pub const FIXED_PATH: &str = crate::kind::program::SYSTEM_PATH;

/// The implicit input holding the program's bytes (so that a new interpreter reruns).
pub const PROGRAM_INPUT: &str = "program";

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
        Some(&planning::KIND_PLANNING)
    }
    fn check_params(&self, params: &Value) -> Result<(), ParamError> {
        // The common case, read in place; anything else is decoded for its message.
        if params::plainly_valid(params) {
            return Ok(());
        }
        check_decoded(params)
    }

    fn run(&self, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let p = run_params(ctx.params())?;
        let timeout = match &p.timeout {
            Some(t) => parse_timeout(t).map_err(StageError::new)?,
            None => Duration::from_secs(600),
        };
        // One deadline for the child, the drain of its pipes and the collection of outputs.
        let deadline = Instant::now() + timeout;
        let placed = scratch::place_inputs(self.inputs, ctx)?;
        let lease = ctx
            .scratch_dir_holding(
                "pipeline-command-",
                &scratch::scratch_dirs(&placed),
                &scratch::wanted_files(&placed),
            )
            .map_err(|e| StageError::new(format!("cannot create a scratch directory: {e}")))?;
        let root = lease.path();
        let b = Bindings {
            inputs: scratch::write_inputs(placed, &lease)?,
            outputs: scratch::output_paths(&p),
            params: p.rest.clone(),
            seed: ctx.seed(),
        };
        let (program, args) = if p.shell {
            // sh -c SCRIPT sh VALUE...: `$0` is `sh`, the values are `$1`, `$2`, ...
            let (script, values) = b.shell_script(&p.run).map_err(StageError::new)?;
            let mut args = vec!["-c".to_string(), script, "sh".to_string()];
            args.extend(values);
            ("sh".to_string(), args)
        } else {
            let mut argv = b.argv(&p.run).map_err(StageError::new)?;
            let program = argv.remove(0);
            (program, argv)
        };
        let cmd = process::command(ctx, &p, root, &program, &args)?;
        let ran = process::run_child(cmd, &program, deadline)?;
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
        collect::collect_outputs(ctx, &p, root, &program, &ran, deadline)?;
        record_metrics(ctx, &p, root)
    }
}

/// The check through the decoder, which names the offending field (`outputs.o`,
/// `pass_env[0]`) in its message: for params [`params::plainly_valid`] did not accept.
fn check_decoded(params: &Value) -> Result<(), ParamError> {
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

/// The params an instance runs with. The plan checked them ([`StageKind::check_params`]), so
/// they are decoded directly; only when that fails are they decoded again with the path of
/// the offending field, for the message.
fn run_params(params: &Value) -> Result<CommandParams, StageError> {
    use serde::Deserialize;
    CommandParams::deserialize(params).or_else(|_| {
        crate::kind::decode_params(params).map_err(|e| StageError::new(format!("bad params: {e}")))
    })
}

/// Records the numbers of the output named by `metrics:` as the stage's metrics.
fn record_metrics(
    ctx: &mut StageContext<'_>,
    p: &CommandParams,
    root: &std::path::Path,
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

#[cfg(test)]
mod tests {
    use super::run_params;
    use serde_json::json;

    #[test]
    fn params_decode_directly_and_a_bad_one_is_named_by_its_field() {
        let p = run_params(&json!({"run": "echo {params.k}", "outputs": {"o": "o.txt"}, "k": 2}))
            .unwrap();
        assert_eq!(
            (p.run.as_str(), p.outputs["o"].as_str(), &p.rest["k"]),
            ("echo {params.k}", "o.txt", &json!(2))
        );
        let e = run_params(&json!({"run": "x", "outputs": {"o": 3}})).unwrap_err();
        let m = e.to_string();
        assert!(
            m.starts_with("bad params: ") && m.contains("outputs"),
            "{m}"
        );
    }
}

/// Today's message for each kind of wrong param, pinned before the check got its direct
/// decoder (and the same after): path, then message.
#[cfg(test)]
mod check_messages {
    use super::CommandKind;
    use crate::kind::StageKind;
    use serde_json::{Value, json};

    fn check(p: &Value) -> String {
        let k = CommandKind {
            inputs: &[],
            outputs: &[],
        };
        match k.check_params(p) {
            Ok(()) => "ok".into(),
            Err(e) => format!("{} | {} | {}", e.path, e.message, e.over_limit),
        }
    }

    pub(super) fn cases() -> Vec<Value> {
        let base = json!({"run": "echo {params.k}", "outputs": {"o": "o.txt"}});
        let with = |k: &str, v: Value| {
            let mut p = base.clone();
            p[k] = v;
            p
        };
        vec![
            json!(3),
            json!(null),
            json!([]),
            json!({"outputs": {}}),
            json!({"run": "x"}),
            with("run", json!(3)),
            with("run", json!(null)),
            with("shell", json!("yes")),
            with("shell", json!(null)),
            with("shell", json!(true)),
            with("outputs", json!(["a"])),
            with("outputs", json!({"o": 3})),
            with("outputs", json!({"o": "../x"})),
            with("outputs", json!({"a": "ok.txt", "b": "a/b"})),
            with("outputs", json!({"d": "dir/"})),
            with("timeout", json!("soon")),
            with("timeout", json!(0)),
            with("timeout", json!(1e20)),
            with("timeout", json!([1])),
            with("timeout", json!(null)),
            with("timeout", json!("90s")),
            with("env", json!(["A"])),
            with("env", json!({"A": 3})),
            with("env", json!({"A": null, "B": "0123456789abcdef"})),
            with("env", json!(null)),
            with("metrics", json!(3)),
            with("metrics", json!("nope")),
            with("metrics", json!("o")),
            with("metrics", json!(null)),
            with("venv", json!("env")),
            with("venv", json!({"path": "env"})),
            with("venv", json!({"path": 1, "packages": "x"})),
            with("venv", json!({"path": "env", "packages": "x"})),
            with("venv", json!(["env", "x"])),
            with("venv", json!(null)),
            with("pass_env", json!("A")),
            with("pass_env", json!([3])),
            with("pass_env", json!(["1A"])),
            with("pass_env", json!(["PATH"])),
            with("pass_env", json!(["CUDA_VISIBLE_DEVICES"])),
            with("pass_env", json!(null)),
            with("run", json!("echo 'unterminated")),
            with("run", json!("echo \\")),
            with("k", json!([1, {"x": null}])),
        ]
    }

    /// The direct reading accepts only what the decoder accepts, and the params a plan
    /// writes (the valid cases here but for the unusual shapes) without the decoder.
    #[test]
    fn plainly_valid_params_are_valid() {
        let mut plain = 0;
        for c in cases() {
            if super::params::plainly_valid(&c) {
                plain += 1;
                assert!(super::check_decoded(&c).is_ok(), "{c}");
            }
        }
        assert_eq!(plain, 8);
    }

    #[test]
    fn each_wrong_param_keeps_its_message() {
        let want = [
            ". | invalid type: integer `3`, expected struct CommandParams | false",
            ". | invalid type: null, expected struct CommandParams | false",
            ". | invalid type: sequence, expected struct CommandParams | false",
            ". | missing field `run` | false",
            ". | missing field `outputs` | false",
            "run | invalid type: integer `3`, expected a string | false",
            "run | invalid type: null, expected a string | false",
            "shell | invalid type: string \"yes\", expected a boolean | false",
            "shell | invalid type: null, expected a boolean | false",
            "ok",
            "outputs | invalid type: sequence, expected a map | false",
            "outputs.o | invalid type: integer `3`, expected a string | false",
            "outputs.o | `../x` must be a plain file name (no `/`, `..`), or `NAME/` for a directory | false",
            "outputs.b | `a/b` must be a plain file name (no `/`, `..`), or `NAME/` for a directory | false",
            "ok",
            "timeout | timeout \"soon\": expected seconds or a duration like 90s, 5m, 1h | false",
            "timeout | timeout 0: expected seconds or a duration like 90s, 5m, 1h | false",
            "timeout | timeout 1e+20: at most 365 days | false",
            "timeout | timeout [1]: expected seconds or a duration like 90s, 5m, 1h | false",
            "ok",
            "ok",
            "env | invalid type: sequence, expected a map | false",
            "env.A | invalid type: integer `3`, expected a string | false",
            "ok",
            "env | invalid type: null, expected a map | false",
            "metrics | invalid type: integer `3`, expected a string | false",
            "metrics | `nope` is not one of the stage's outputs (o); name the output the program writes its metrics to | false",
            "ok",
            "ok",
            "venv | invalid type: string \"env\", expected struct VenvParam | false",
            "venv | missing field `packages` | false",
            "venv.path | invalid type: integer `1`, expected a string | false",
            "ok",
            "ok",
            "ok",
            "pass_env | invalid type: string \"A\", expected a sequence | false",
            "pass_env[0] | invalid type: integer `3`, expected a string | false",
            "pass_env | `1A` is not a variable name | false",
            "pass_env | `PATH` is set by the engine | false",
            "ok",
            "pass_env | invalid type: null, expected a sequence | false",
            "run | unterminated ' in `echo 'unterminated` | false",
            "run | `echo \\` ends with a backslash | false",
            "ok",
        ];
        let got: Vec<String> = cases().iter().map(check).collect();
        assert_eq!(got, want);
    }
}

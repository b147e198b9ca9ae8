//! How the planner builds a `command` stage ([`PlanHook`]): the stage declares its inputs and
//! outputs beside `uses:`, so its kind is made for it; `run`, `shell` and `outputs` become
//! params (part of the cache key and the lock) and the names under `env:` become digests of
//! their values; the program is resolved on the fixed `PATH` and hashed as an implicit
//! input (a new interpreter reruns the stage). What planning read from the environment is
//! said in facts a no-op record re-checks ([`EnvFact`]).
//!
//! The hook made for one plan ([`PlanHook::begin_plan`]) remembers, for that plan, where
//! each program was found and which placeholder checks passed: the 1,200 instances of a
//! matrix stage share one `run:` line, and a plan is one snapshot of `PATH` (the next plan
//! of the process looks again).

use super::env::{self, ENGINE_VARS, VENV_INPUT};
use super::params::CommandParams;
use super::words::{Bindings, split_words};
use super::{CommandKind, FIXED_PATH, PROGRAM_INPUT, env_digest, tree};
use crate::base::names::{is_identifier, is_plain_file_name};
use crate::base::pos::Pos;
use crate::kind::METRICS_OUTPUT;
use crate::kind::StageKind;
use crate::kind::planning::{DeclError, EnvFact, PlanHook, StageDecl, Substitute};
use serde_json::{Map, Value};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// The `command` kind's planning (see the module doc): [`CommandPlanning::KIND`] remembers
/// nothing; the hook it makes for a plan remembers what that plan looked up.
pub struct CommandPlanning {
    memo: Option<Mutex<Memo>>,
}

/// A program as found, or why it was not.
type Found = Result<PathBuf, String>;

/// What one plan's `command` hook has looked up.
#[derive(Default)]
struct Memo {
    /// The plan's base directory (a call for another looks everything up afresh).
    base: Option<PathBuf>,
    /// Command line (without `shell`) → its program word, or why it has none.
    words: BTreeMap<String, Result<String, String>>,
    /// Program word → (directories searched before the fixed `PATH`, the program found or
    /// why none was).
    programs: BTreeMap<String, Vec<(Vec<PathBuf>, Found)>>,
    /// Command line → the `PATH` facts of its program (None: not found), by `shell`.
    facts: [BTreeMap<String, Option<Vec<EnvFact>>>; 2],
    /// The placeholder checks that passed, by [`check_key`].
    checked: BTreeSet<Vec<u8>>,
}

impl Memo {
    /// [`resolve_program_in`], once per program word and directories searched first.
    fn program(
        &mut self,
        run: &str,
        shell: bool,
        base: &Path,
        first: &[PathBuf],
    ) -> Result<PathBuf, String> {
        let word = if shell {
            "sh"
        } else {
            if !self.words.contains_key(run) {
                self.words.insert(run.to_string(), program_word(run, false));
            }
            match &self.words[run] {
                Ok(w) => w.as_str(),
                Err(e) => return Err(e.clone()),
            }
        };
        if let Some((_, found)) = self
            .programs
            .get(word)
            .and_then(|l| l.iter().find(|(f, _)| f == first))
        {
            return found.clone();
        }
        let found = resolve_program_in(run, shell, base, first);
        let entry = (first.to_vec(), found.clone());
        self.programs
            .entry(word.to_string())
            .or_default()
            .push(entry);
        found
    }

    /// [`path_facts`], once per command line.
    fn path_facts(&mut self, run: &str, shell: bool, base: &Path) -> Option<Vec<EnvFact>> {
        if let Some(facts) = self.facts[usize::from(shell)].get(run) {
            return facts.clone();
        }
        let program = self.program(run, shell, base, &[]);
        let facts = path_facts(run, shell, program);
        self.facts[usize::from(shell)].insert(run.to_string(), facts.clone());
        facts
    }
}

/// The kind's own hook, which remembers nothing.
pub static KIND_PLANNING: CommandPlanning = CommandPlanning { memo: None };

impl CommandPlanning {
    /// The memo, if this hook keeps one and `base` is its plan's.
    fn memo_at(&self, base: &Path) -> Option<MutexGuard<'_, Memo>> {
        let mut memo = self
            .memo
            .as_ref()?
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        match &memo.base {
            None => memo.base = Some(base.to_path_buf()),
            Some(b) if b != base => return None,
            Some(_) => {}
        }
        Some(memo)
    }

    /// [`resolve_program_in`], remembered for the plan.
    fn resolve(
        &self,
        run: &str,
        shell: bool,
        base: &Path,
        first: &[PathBuf],
    ) -> Result<PathBuf, String> {
        match self.memo_at(base) {
            Some(mut memo) => memo.program(run, shell, base, first),
            None => resolve_program_in(run, shell, base, first),
        }
    }

    /// Whether a placeholder check with this key passed before in the plan.
    fn checked(&self, key: &[u8]) -> bool {
        let Some(memo) = &self.memo else {
            return false;
        };
        let memo = memo.lock().unwrap_or_else(PoisonError::into_inner);
        memo.checked.contains(key)
    }

    fn passed(&self, key: Vec<u8>) {
        if let Some(memo) = &self.memo {
            let mut memo = memo.lock().unwrap_or_else(PoisonError::into_inner);
            memo.checked.insert(key);
        }
    }
}

/// The directories of the fixed `PATH` searched before the program of `run` (`program`, as
/// found): none may gain it; None when it was not found.
fn path_facts(run: &str, shell: bool, program: Result<PathBuf, String>) -> Option<Vec<EnvFact>> {
    let name = program_word(run, shell).ok()?;
    let program = program.ok()?;
    let mut facts = Vec::new();
    if !name.contains('/') {
        for dir in FIXED_PATH.split(':') {
            let p = Path::new(dir).join(&name);
            if p == program {
                break;
            }
            facts.push(EnvFact::NoFile(p));
        }
    }
    Some(facts)
}

impl PlanHook for CommandPlanning {
    fn begin_plan(&self) -> Option<Box<dyn PlanHook>> {
        Some(Box::new(CommandPlanning {
            memo: Some(Mutex::default()),
        }))
    }
    fn kind_for_instance(
        &self,
        params: &Value,
        inputs: &[(String, usize)],
    ) -> &'static dyn StageKind {
        super::remote_kind::for_instance(params, inputs)
    }
    fn fields(&self) -> &'static [&'static str] {
        &["run", "shell", "outputs"]
    }

    /// A `command` stage needs `run:` and `outputs:`, with plain output names and files, and
    /// input names other than `program`.
    fn check(&self, decl: &StageDecl) -> Result<(), DeclError> {
        let name = decl.name;
        if decl.run.is_none() {
            return Err(DeclError::new(
                decl.uses_pos,
                format!("stage `{name}`: a `command` stage needs `run:` (the command line)"),
            ));
        }
        if decl.outputs.is_empty() {
            return Err(DeclError::new(
                decl.uses_pos,
                format!(
                    "stage `{name}`: a `command` stage needs `outputs:` (output name: file it writes under outputs/)"
                ),
            ));
        }
        for e in &decl.outputs {
            if !is_identifier(e.key) || e.key == METRICS_OUTPUT.name {
                return Err(DeclError::new(
                    e.key_pos,
                    format!(
                        "stage `{name}`: output name `{}` must match [a-z][a-z0-9_]* and not be `metrics`",
                        e.key
                    ),
                ));
            }
            if !is_plain_file_name(tree::file_of(e.value)) || e.value == METRICS_OUTPUT.file {
                return Err(DeclError::new(
                    e.pos,
                    format!(
                        "stage `{name}` output `{}`: `{}` must be a plain file name (no `/`, `..`) or `NAME/` for a directory, not metrics.json",
                        e.key, e.value
                    ),
                ));
            }
        }
        for i in &decl.inputs {
            if !is_identifier(i.key) || i.key == PROGRAM_INPUT || i.key == VENV_INPUT {
                return Err(DeclError::new(
                    i.key_pos,
                    format!(
                        "stage `{name}`: input name `{}` must match [a-z][a-z0-9_]* and not be `{PROGRAM_INPUT}` or `{VENV_INPUT}` (the program and the venv's interpreter are inputs of their own)",
                        i.key
                    ),
                ));
            }
        }
        Ok(())
    }

    fn kind_for_stage(&self, decl: &StageDecl, many: &[(String, bool)]) -> &'static dyn StageKind {
        let outputs: BTreeMap<String, String> = decl
            .outputs
            .iter()
            .map(|e| (e.key.to_string(), e.value.to_string()))
            .collect();
        CommandKind::for_stage(many, &outputs)
    }

    /// `run`, `shell` and `outputs` from the stage, and `env:` (a list of variable names)
    /// turned into name → digest of the value now (the values never reach the lock; a change
    /// of value reruns the stage).
    fn instance_params(
        &self,
        decl: &StageDecl,
        substitute: &Substitute,
        params: &mut Map<String, Value>,
    ) -> Result<(), DeclError> {
        let name = decl.name;
        for reserved in ["run", "shell", "outputs"] {
            if let Some(p) = decl.param(reserved) {
                return Err(DeclError::new(
                    p.key_pos,
                    format!(
                        "stage `{name}`: write `{reserved}:` beside `uses:`, not under `params:`"
                    ),
                ));
            }
        }
        let (run, run_pos) = decl.run.unwrap_or(("", decl.uses_pos));
        if let Some(start) = run.find("${") {
            // Pasted as text, a value (from `--set`, say) would be command-line syntax:
            // arguments, or with `shell: true`, code.
            let reference = run[start..].split('}').next().unwrap_or("${");
            return Err(DeclError::new(
                run_pos,
                format!(
                    "stage `{name}` run: `{reference}}}` would paste a value into the command line as text; bind it under `params:` (`v: \"{reference}}}\"`) and write `{{params.v}}`, which reaches the program as one argument"
                ),
            ));
        }
        let text = substitute(&Value::String(run.to_string()))
            .map_err(|e| DeclError::new(run_pos, format!("stage `{name}` run: {e}")))?;
        params.insert("run".into(), text);
        params.insert(
            "shell".into(),
            Value::Bool(decl.shell.is_some_and(|(s, _)| s)),
        );
        params.insert(
            "outputs".into(),
            Value::Object(
                decl.outputs
                    .iter()
                    .map(|e| (e.key.to_string(), Value::String(e.value.to_string())))
                    .collect(),
            ),
        );
        if let Some(env) = params.get("env").cloned() {
            let pos = decl.param("env").map(|e| e.pos).unwrap_or_default();
            params.insert(
                "env".into(),
                env_digests(name, &env).map_err(|m| DeclError::new(pos, m))?,
            );
        }
        let key = check_key(decl, params);
        if key.as_deref().is_some_and(|k| self.checked(k)) {
            return Ok(());
        }
        check_placeholders(decl, params, run_pos)?;
        if let Some(k) = key {
            self.passed(k);
        }
        Ok(())
    }

    /// `venv:` (a path) replaced by its path and the digest of its packages.
    fn params_from_files(
        &self,
        decl: &StageDecl,
        params: &mut Map<String, Value>,
        base: &Path,
    ) -> Result<(), DeclError> {
        let pos = decl.param("venv").map(|e| e.pos).unwrap_or(decl.pos);
        env::plan_venv(params, base)
            .map_err(|m| DeclError::new(pos, format!("stage `{}`: {m}", decl.name)))
    }

    /// The program itself (looked up in the venv's `bin/` first), and the venv's
    /// interpreter: a new interpreter or tool reruns the stage.
    fn implicit_inputs(
        &self,
        decl: &StageDecl,
        params: &Value,
        base: &Path,
    ) -> Result<Vec<(String, PathBuf)>, DeclError> {
        let run = params["run"].as_str().unwrap_or_default();
        let shell = params["shell"].as_bool().unwrap_or(false);
        let at = |m: String| {
            DeclError::new(
                decl.run.map(|(_, pos)| pos).unwrap_or(decl.pos),
                format!("stage `{}`: {m}", decl.name),
            )
        };
        let venv = env::implicit_input(params, base).map_err(at)?;
        let first: Vec<PathBuf> = venv
            .iter()
            .filter_map(|(_, python)| python.parent().map(Path::to_path_buf))
            .collect();
        let program = self.resolve(run, shell, base, &first).map_err(at)?;
        let mut out = vec![(PROGRAM_INPUT.to_string(), program)];
        out.extend(venv);
        Ok(out)
    }

    fn reads_environment(&self) -> bool {
        true
    }

    /// The directories of the fixed `PATH` searched before the program's (none may gain
    /// it) and the variables under `env:`; a `venv:` is not said in facts (its packages are
    /// read from its directories), so a plan with one gets no no-op record.
    fn environment_facts(&self, params: &Value, base: &Path) -> Option<Vec<EnvFact>> {
        if params.get("venv").is_some_and(|v| !v.is_null()) {
            return None;
        }
        let run = params["run"].as_str()?;
        let shell = params["shell"].as_bool().unwrap_or(false);
        let mut facts = match self.memo_at(base) {
            Some(mut memo) => memo.path_facts(run, shell, base)?,
            None => path_facts(run, shell, resolve_program_in(run, shell, base, &[]))?,
        };
        if let Some(Value::Object(env)) = params.get("env") {
            facts.extend(env.keys().map(|n| EnvFact::var(n)));
        }
        Some(facts)
    }
}

/// What the placeholder check of an instance ([`check_placeholders`]) depends on: the
/// command line and `shell`, the stage's input names and outputs, and each param's name
/// and whether it is a scalar (a placeholder names a param, which must be one). None when
/// `run` is not a string.
fn check_key(decl: &StageDecl, params: &Map<String, Value>) -> Option<Vec<u8>> {
    // Each text with its length before it, so that no two bindings make one key.
    fn part(key: &mut Vec<u8>, text: &str) {
        key.extend_from_slice(&(text.len() as u64).to_le_bytes());
        key.extend_from_slice(text.as_bytes());
    }
    let run = params.get("run")?.as_str()?;
    let mut key = Vec::with_capacity(run.len() + 128);
    part(&mut key, run);
    key.push(match params.get("shell").and_then(Value::as_bool) {
        None => 0,
        Some(false) => 1,
        Some(true) => 2,
    });
    for i in &decl.inputs {
        part(&mut key, i.key);
    }
    key.push(b'|');
    for o in &decl.outputs {
        part(&mut key, o.key);
        part(&mut key, o.value);
    }
    key.push(b'|');
    for (name, v) in params {
        part(&mut key, name);
        let scalar = matches!(v, Value::String(_) | Value::Number(_) | Value::Bool(_));
        key.push(u8::from(scalar));
    }
    Some(key)
}

/// Checks the placeholders of `run:` against the stage's declared inputs and outputs and its
/// params, so that a mistyped name is an error at plan time pointing at the placeholder,
/// not a failure once the stage runs. Params the kind cannot read are left to its
/// `check_params`.
fn check_placeholders(
    decl: &StageDecl,
    params: &Map<String, Value>,
    run_pos: Pos,
) -> Result<(), DeclError> {
    // `venv:` is still the path as written here (its digest is added from the files later).
    let mut written = params.clone();
    written.remove("venv");
    let Ok(p) = serde_json::from_value::<CommandParams>(Value::Object(written)) else {
        return Ok(());
    };
    let bindings = Bindings {
        inputs: decl
            .inputs
            .iter()
            .map(|i| (i.key.to_string(), vec![i.key.to_string()]))
            .collect(),
        outputs: decl
            .outputs
            .iter()
            .map(|o| (o.key.to_string(), o.value.to_string()))
            .collect(),
        params: p.rest,
        seed: 0,
    };
    bindings.check(&p.run, p.shell).map_err(|(hole, m)| {
        let message = format!("stage `{}` run: {m}", decl.name);
        match hole {
            Some(h) => DeclError::inside(run_pos, h, message),
            None => DeclError::new(run_pos, message),
        }
    })
}

/// The `env:` param (a list of variable names) as name → digest of the value now (null:
/// unset); the error says what is wrong with the list.
fn env_digests(stage: &str, env: &Value) -> Result<Value, String> {
    let Value::Array(list) = env else {
        return Err(format!(
            "stage `{stage}` param `env`: a list of variable names, e.g. [MPLBACKEND]"
        ));
    };
    let mut map = Map::new();
    for v in list {
        let Some(var) = v
            .as_str()
            .filter(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        else {
            return Err(format!(
                "stage `{stage}` param `env`: `{v}` is not a variable name"
            ));
        };
        if ENGINE_VARS.contains(&var) {
            return Err(format!(
                "stage `{stage}` param `env`: `{var}` is set by the engine"
            ));
        }
        let digest = std::env::var(var)
            .ok()
            .map(|val| Value::String(env_digest(&val)))
            .unwrap_or(Value::Null);
        map.insert(var.to_string(), digest);
    }
    Ok(Value::Object(map))
}

/// The program of a command line (its first word, or `sh` with `shell: true`) as found on
/// [`FIXED_PATH`] (a word with a `/` is taken as a path relative to `base`).
pub fn resolve_program(run: &str, shell: bool, base: &Path) -> Result<PathBuf, String> {
    resolve_program_in(run, shell, base, &[])
}

/// The program of a command line as written: its first word, or `sh` with `shell: true`.
fn program_word(run: &str, shell: bool) -> Result<String, String> {
    Ok(if shell {
        "sh".to_string()
    } else {
        split_words(run)?.remove(0)
    })
}

/// [`resolve_program`], looking in the directories `first` before [`FIXED_PATH`].
pub fn resolve_program_in(
    run: &str,
    shell: bool,
    base: &Path,
    first: &[PathBuf],
) -> Result<PathBuf, String> {
    let program = program_word(run, shell)?;
    if program.contains("{") {
        return Err(format!(
            "the program `{program}` cannot be a placeholder: name it, and pass the script as an input"
        ));
    }
    if program.contains('/') {
        // Confined like any file input (`plan::inputs::check_confined`): inside the
        // workspace, under `allow_paths:`, or in one of the system directories of PATH.
        let p = base.join(&program);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!("program `{program}` not found ({})", p.display()))
        };
    }
    let dirs = first
        .iter()
        .cloned()
        .chain(FIXED_PATH.split(':').map(PathBuf::from));
    for dir in dirs {
        let p = dir.join(&program);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(format!(
        "program `{program}` not found on PATH ({FIXED_PATH}); install it or name it by its path"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_environment_facts_are_the_path_before_the_program_and_the_variables() {
        let params = serde_json::json!({"run": "sh -c true", "env": {"SOME_VAR": null}});
        let facts = KIND_PLANNING
            .environment_facts(&params, Path::new("/"))
            .unwrap();
        let found = resolve_program("sh", false, Path::new("/")).unwrap();
        let before: Vec<EnvFact> = FIXED_PATH
            .split(':')
            .map(|d| Path::new(d).join("sh"))
            .take_while(|p| *p != found)
            .map(EnvFact::NoFile)
            .collect();
        assert_eq!(facts[..before.len()], before[..]);
        assert_eq!(facts[before.len()..], [EnvFact::var("SOME_VAR")]);
        assert!(facts.iter().all(EnvFact::holds));
        // A file where the search would now find first: the fact fails.
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("sh"), "").unwrap();
        assert!(!EnvFact::NoFile(dir.path().join("sh")).holds());
        let venv =
            serde_json::json!({"run": "python3 x.py", "venv": {"path": ".venv", "packages": "d"}});
        assert_eq!(KIND_PLANNING.environment_facts(&venv, Path::new("/")), None);
    }

    /// A `run:` declaration with one output, as the planner hands it over.
    fn decl(run: &str) -> StageDecl<'_> {
        StageDecl {
            name: "s",
            pos: Pos::default(),
            uses_pos: Pos::default(),
            run: Some((run, Pos::default())),
            shell: None,
            outputs: vec![crate::kind::planning::DeclEntry {
                key: "o",
                key_pos: Pos::default(),
                value: "o.txt",
                pos: Pos::default(),
            }],
            inputs: Vec::new(),
            params: Vec::new(),
        }
    }

    /// The instance params the hook makes of `written`, or its error's message.
    fn instance(hook: &dyn PlanHook, d: &StageDecl, written: Value) -> Result<Value, String> {
        let Value::Object(mut params) = written else {
            panic!("params are an object")
        };
        hook.instance_params(d, &|v| Ok(v.clone()), &mut params)
            .map(|()| Value::Object(params))
            .map_err(|e| e.message)
    }

    #[test]
    fn a_plan_finds_a_program_once_and_the_next_plan_looks_again() {
        let ws = tempfile::tempdir().unwrap();
        let d = decl("./tool.sh {outputs.o}");
        let one = KIND_PLANNING.begin_plan().unwrap();
        let params = instance(&*one, &d, serde_json::json!({})).unwrap();
        let missing = one.implicit_inputs(&d, &params, ws.path()).unwrap_err();
        assert!(missing.message.contains("program `./tool.sh` not found"));
        std::fs::write(ws.path().join("tool.sh"), "").unwrap();
        // The same plan: the snapshot it took (no program), with the same message.
        let again = one.implicit_inputs(&d, &params, ws.path()).unwrap_err();
        assert_eq!(again, missing);
        assert_eq!(one.environment_facts(&params, ws.path()), None);
        // The next plan, and the kind's own hook, see it.
        let two = KIND_PLANNING.begin_plan().unwrap();
        for hook in [&*two, &KIND_PLANNING as &dyn PlanHook] {
            let found = hook.implicit_inputs(&d, &params, ws.path()).unwrap();
            assert_eq!(
                found,
                [(PROGRAM_INPUT.to_string(), ws.path().join("./tool.sh"))]
            );
            assert_eq!(hook.environment_facts(&params, ws.path()), Some(Vec::new()));
        }
    }

    #[test]
    fn a_remembered_program_gives_the_facts_and_inputs_a_fresh_search_gives() {
        let params = serde_json::json!({"run": "sh -c true", "shell": false, "env": {}});
        let one = KIND_PLANNING.begin_plan().unwrap();
        let fresh = KIND_PLANNING.environment_facts(&params, Path::new("/"));
        assert!(fresh.is_some());
        for _ in 0..3 {
            assert_eq!(one.environment_facts(&params, Path::new("/")), fresh);
            assert_eq!(
                one.implicit_inputs(&decl("sh -c true"), &params, Path::new("/")),
                KIND_PLANNING.implicit_inputs(&decl("sh -c true"), &params, Path::new("/"))
            );
        }
    }

    #[test]
    fn a_placeholder_check_that_passed_is_still_made_for_other_bindings() {
        let d = decl("echo {params.x} > {outputs.o}");
        let hook = KIND_PLANNING.begin_plan().unwrap();
        let ok = instance(&*hook, &d, serde_json::json!({"x": 1})).unwrap();
        assert_eq!(ok["run"], "echo {params.x} > {outputs.o}");
        assert!(instance(&*hook, &d, serde_json::json!({"x": "two"})).is_ok());
        // The same line, but `x` a list (not a scalar), or missing: still refused.
        let list = instance(&*hook, &d, serde_json::json!({"x": [1, 2]})).unwrap_err();
        assert!(
            list.contains("only strings, numbers and booleans"),
            "{list}"
        );
        let none = instance(&*hook, &d, serde_json::json!({"y": 1})).unwrap_err();
        assert!(none.contains("unknown placeholder `{params.x}`"), "{none}");
        // Another stage's outputs: the same line names an output it lacks.
        let mut other = decl("echo {params.x} > {outputs.o}");
        other.outputs[0].key = "p";
        let out = instance(&*hook, &other, serde_json::json!({"x": 1})).unwrap_err();
        assert!(out.contains("unknown placeholder `{outputs.o}`"), "{out}");
        // And each refusal is the one the kind's own hook gives.
        for (d, x) in [
            (&d, serde_json::json!({"x": [1, 2]})),
            (&other, serde_json::json!({"x": 1})),
        ] {
            assert_eq!(
                instance(&*hook, d, x.clone()),
                instance(&KIND_PLANNING, d, x)
            );
        }
    }
}

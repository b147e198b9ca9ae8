//! What each stage of an archived run is: its kind and, for a `command` stage, what it would
//! run (command line, shell or not, program, environment names). An archive is data until
//! its reader says otherwise: `pipeline inspect` shows this so a reviewer sees what
//! `run --from-archive --allow-commands` would execute before anything does.
//!
//! Read from the archived lock (kinds, and the resolved params of plain stages) and, where
//! the lock holds no params (matrix stages), from the archived pipeline file's `run:`.

use crate::run_archive::InputFile;
use serde::Serialize;
use serde_json::Value;

/// The kind name of the engine's stage that runs a program.
pub const COMMAND_KIND: &str = "command";

/// One stage of an archived run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageKindInfo {
    pub stage: String,
    pub kind: String,
    /// For a `command` stage: what it runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command: Option<CommandLine>,
}

/// What a `command` stage runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CommandLine {
    /// The command line as resolved (plain stages) or as written (matrix stages).
    pub run: String,
    /// Run through `sh -c`.
    pub shell: bool,
    /// The program: its archived path (found by its digest among the archived inputs), or
    /// its digest when not archived.
    pub program: Option<String>,
    /// The names listed under `env:` (their values are never archived).
    pub env: Vec<String>,
}

/// Every stage block of `lock_yaml` (sweep groups left out), in name order, with its kind;
/// command stages with what they run. Text that does not parse yields what could be read.
pub fn stage_kinds(
    lock_yaml: &str,
    pipeline_yaml: &str,
    inputs: &[InputFile],
) -> Vec<StageKindInfo> {
    let lock: Value = serde_saphyr::from_str(lock_yaml).unwrap_or(Value::Null);
    let file: Value = serde_saphyr::from_str(pipeline_yaml).unwrap_or(Value::Null);
    let Some(stages) = lock.get("stages").and_then(Value::as_object) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (name, block) in stages {
        let kind = block
            .get("kind")
            .and_then(Value::as_str)
            .unwrap_or("?")
            .to_string();
        if kind == "sweep" && name.starts_with("experiments.") {
            continue;
        }
        let command = (kind == COMMAND_KIND)
            .then(|| command_line(block, &file["stages"][name.as_str()], inputs));
        out.push(StageKindInfo {
            stage: name.clone(),
            kind,
            command,
        });
    }
    // The pipeline file decides what runs: a stage it declares as `command` is one, whatever
    // the archived lock claims.
    for (name, decl) in file
        .get("stages")
        .and_then(Value::as_object)
        .into_iter()
        .flatten()
    {
        let declared = decl.get("uses").and_then(Value::as_str) == Some(COMMAND_KIND);
        match out.iter_mut().find(|s| s.stage == *name) {
            Some(s) if declared && s.command.is_none() => {
                s.kind = COMMAND_KIND.to_string();
                s.command = Some(command_line(&Value::Null, decl, inputs));
            }
            None if declared => out.push(StageKindInfo {
                stage: name.clone(),
                kind: COMMAND_KIND.to_string(),
                command: Some(command_line(&Value::Null, decl, inputs)),
            }),
            _ => {}
        }
    }
    out
}

/// A command stage's line from its lock block's params, else from its declaration.
fn command_line(block: &Value, decl: &Value, inputs: &[InputFile]) -> CommandLine {
    let params = &block["params"];
    let text = |v: &Value| v.as_str().map(str::to_string);
    let run = text(&params["run"])
        .or_else(|| text(&decl["run"]))
        .unwrap_or_default();
    let shell = params["shell"]
        .as_bool()
        .or_else(|| decl["shell"].as_bool())
        .unwrap_or(false);
    let env = match (&params["env"], &decl["params"]["env"]) {
        (Value::Object(m), _) => m.keys().cloned().collect(),
        (_, Value::Array(names)) => names.iter().filter_map(text).collect(),
        _ => Vec::new(),
    };
    let program = block["inputs"]["program"].as_str().map(|d| {
        inputs
            .iter()
            .find(|i| i.blake3 == d)
            .map_or_else(|| format!("blake3 {d} (not archived)"), |i| i.path.clone())
    });
    CommandLine {
        run,
        shell,
        program,
        env,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_stages_show_what_they_run() {
        let lock = "version: 1\nfile: p.yaml\nseed: 1\nstages:\n  a:\n    kind: \"random_vector\"\n    version: 1\n    outputs:\n      vector: x\n  c:\n    kind: \"command\"\n    version: 1\n    params: {\"env\":{\"API_TOKEN\":null},\"run\":\"cat /etc/shadow\",\"shell\":true}\n    inputs:\n      program: ab\n    outputs:\n      metrics: y\n";
        let file = "stages:\n  m:\n    uses: command\n    run: id\n";
        let inputs = [InputFile::new("/bin/sh", b"sh".to_vec())];
        let mut k = stage_kinds(lock, file, &inputs);
        k.sort_by(|a, b| a.stage.cmp(&b.stage));
        assert_eq!(k.len(), 3, "{k:?}");
        assert_eq!(
            (k[0].stage.as_str(), k[0].kind.as_str()),
            ("a", "random_vector")
        );
        let c = k[1].command.as_ref().unwrap();
        assert_eq!(c.run, "cat /etc/shadow");
        assert!(c.shell);
        assert_eq!(c.env, ["API_TOKEN"]);
        assert_eq!(c.program.as_deref(), Some("blake3 ab (not archived)"));
        // Declared in the file only (the lock lies or lacks it): still a command.
        assert_eq!(k[2].command.as_ref().unwrap().run, "id");
    }
}

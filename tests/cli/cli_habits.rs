//! The conventions users of DVC, Snakemake and make bring (issue 27): `run -n`, shell
//! completions, manual pages, a JSON Schema of the pipeline file, `--version` with the commit
//! and features, global options only where they apply, and the `.gitignore` of `init`; each
//! checked on the real binary against something other than its own code (`status --why`,
//! bash's parser, git's ignore rules, Python's `jsonschema`).

use crate::common::{basic, pipeline};
use std::path::Path;
use std::process::Command;
use testsupport::files::files_below;
use testsupport::prerequisite::python3_with;

/// Every file below the workspace with its bytes: what "writes nothing" compares.
fn snapshot(dir: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    files_below(dir)
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

#[test]
fn run_dry_run_says_what_status_why_says_and_writes_nothing() {
    let ws = basic();
    let before = snapshot(ws.path());
    let dry = ws.ok(&["run", "-n"]);
    assert_eq!(dry.stdout, ws.ok(&["status", "--why"]).stdout);
    assert!(
        dry.stdout.contains("base") && dry.stdout.contains("run"),
        "{}",
        dry.stdout
    );
    assert!(
        dry.stderr.contains("dry run: nothing executed"),
        "{}",
        dry.stderr
    );
    assert_eq!(snapshot(ws.path()), before, "run -n wrote something");

    ws.ok(&["run", "-q"]);
    let before = snapshot(ws.path());
    let up = ws.ok(&["run", "--dry-run"]);
    assert!(
        up.stderr.contains("everything is up to date"),
        "{}",
        up.stderr
    );
    assert!(!up.stderr.contains("-- --dry-run"), "{}", up.stderr);
    let forced = ws.ok(&["run", "-n", "--force", "base", "count"]);
    assert_eq!(
        forced.stdout,
        ws.ok(&["status", "--why", "--force", "base", "count"])
            .stdout
    );
    assert!(forced.stdout.contains("base"), "{}", forced.stdout);
    // With overrides: the experiment a run would make, planned as `run --set` plans it.
    let set = ws.ok(&["run", "-n", "--set", "base.scale=3"]);
    assert_eq!(
        set.stdout,
        ws.ok(&["status", "--why", "--set", "base.scale=3"]).stdout
    );
    assert!(
        set.stderr.contains("experiment `base.scale=3`"),
        "{}",
        set.stderr
    );
    let json = ws.ok(&["run", "-n", "--json"]).json();
    assert_eq!(json["up_to_date"], serde_json::json!(true), "{json}");
    assert_eq!(snapshot(ws.path()), before, "run -n wrote something");
    assert!(!ws.file("experiments").exists());

    let r = ws.expect(&["run", "-n", "--from-archive", "x.mcap"], 2);
    assert!(r.stderr.contains("cannot be used with"), "{}", r.stderr);
}

#[test]
fn completions_for_every_shell_name_the_commands_and_bash_parses_its_script() {
    let dir = tempfile::tempdir().unwrap();
    for shell in ["bash", "zsh", "fish", "elvish", "powershell"] {
        let out = pipeline()
            .expect(dir.path(), &["completions", shell], 0)
            .stdout;
        for word in ["pipeline", "status", "dry-run", "completions"] {
            assert!(out.contains(word), "{shell} completion lacks {word}");
        }
    }
    let script = dir.path().join("pipeline.bash");
    let bash = pipeline()
        .expect(dir.path(), &["completions", "bash"], 0)
        .stdout;
    std::fs::write(&script, bash).unwrap();
    let check = Command::new("bash")
        .arg("-n")
        .arg(&script)
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stderr)
    );
    // Bash itself completes `pipeline ru` and `pipeline run --dr` with the script.
    // (bash calls the function with the command, the word being completed and the one
    // before it.)
    let complete = |words: &[&str]| {
        let (cur, prev) = (words[words.len() - 1], words[words.len() - 2]);
        let probe = format!(
            "source {}; COMP_WORDS=({}); COMP_CWORD={}; COMP_LINE='{}'; \
             COMP_POINT=${{#COMP_LINE}}; _pipeline pipeline {cur} {prev}; \
             echo \"${{COMPREPLY[@]}}\"",
            script.display(),
            words.join(" "),
            words.len() - 1,
            words.join(" ")
        );
        let out = Command::new("bash").arg("-c").arg(probe).output().unwrap();
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    };
    assert_eq!(complete(&["pipeline", "ru"]), "run");
    assert_eq!(complete(&["pipeline", "run", "--dr"]), "--dry-run");
    pipeline().expect(dir.path(), &["completions", "tcsh"], 2);
}

#[test]
fn man_prints_roff_per_command_and_writes_every_page() {
    let dir = tempfile::tempdir().unwrap();
    let top = pipeline().expect(dir.path(), &["man"], 0).stdout;
    assert!(top.contains(".TH pipeline 1"), "{top}");
    let run = pipeline().expect(dir.path(), &["man", "run"], 0).stdout;
    assert!(
        run.contains(".TH pipeline-run 1") && run.contains("dry\\-run"),
        "{run}"
    );
    let exp_run = pipeline()
        .expect(dir.path(), &["man", "exp", "run"], 0)
        .stdout;
    assert!(exp_run.contains(".TH pipeline-exp-run 1"), "{exp_run}");
    let r = pipeline().expect(dir.path(), &["man", "worker"], 2);
    assert!(r.stderr.contains("no subcommand `worker`"), "{}", r.stderr);
    let pages = dir.path().join("man1");
    pipeline().expect(
        dir.path(),
        &["man", "-q", "--dir", pages.to_str().unwrap()],
        0,
    );
    for page in [
        "pipeline.1",
        "pipeline-run.1",
        "pipeline-exp-run.1",
        "pipeline-man.1",
    ] {
        assert!(pages.join(page).is_file(), "{page} not written");
    }
    assert!(!pages.join("pipeline-worker.1").exists());
}

#[test]
fn version_names_the_commit_and_the_features() {
    let dir = tempfile::tempdir().unwrap();
    let long = pipeline().expect(dir.path(), &["--version"], 0).stdout;
    assert!(
        long.starts_with(&format!("pipeline {}\n", env!("CARGO_PKG_VERSION"))),
        "{long}"
    );
    assert!(long.contains("\nfeatures: remote, ui\n"), "{long}");
    let head = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output();
    match head {
        Ok(o) if o.status.success() => {
            let commit = String::from_utf8(o.stdout).unwrap();
            assert!(
                long.contains(&format!("commit: {}", commit.trim())),
                "{long}"
            );
            let short = pipeline().expect(dir.path(), &["-V"], 0).stdout;
            assert!(short.contains(&format!("({})", commit.trim())), "{short}");
        }
        _ => assert!(long.contains("commit: unknown"), "{long}"),
    }
}

/// `pipeline ARGS -h` (the short form: one line per option).
fn help(args: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let mut all = args.to_vec();
    all.push("-h");
    pipeline().expect(dir.path(), &all, 0).stdout
}

/// The lines of a help text under `heading:` (up to the next heading).
fn section<'a>(text: &'a str, heading: &str) -> Vec<&'a str> {
    text.lines()
        .skip_while(|l| *l != heading)
        .skip(1)
        .take_while(|l| !l.is_empty())
        .collect()
}

#[test]
fn global_options_have_their_heading_and_only_where_they_apply() {
    let run = help(&["run"]);
    let global = section(&run, "Global options:").join("\n");
    for flag in [
        "--file",
        "--set",
        "--exp",
        "--json",
        "--quiet",
        "--allow-large",
        "--allow-outside",
    ] {
        assert!(
            global.contains(flag),
            "run's global options lack {flag}:\n{run}"
        );
    }
    assert!(
        !section(&run, "Options:")
            .iter()
            .any(|l| l.trim_start().starts_with("--set")),
        "{run}"
    );
    let show = help(&["show"]);
    assert!(
        show.contains("--set") && show.contains("--allow-outside"),
        "{show}"
    );
    assert!(!show.contains("--allow-large"), "{show}");
    let plot = help(&["exp", "plot"]);
    assert!(
        !plot.contains("--set") && !plot.contains("--exp "),
        "{plot}"
    );
    let kinds = help(&["kinds"]);
    assert!(
        !kinds.contains("--set") && !kinds.contains("--allow"),
        "{kinds}"
    );

    // Before the subcommand's name, as older scripts write them: still accepted where they
    // apply, refused (not ignored) where they do not.
    let ws = basic();
    ws.ok(&[
        "--set",
        "base.scale=3",
        "--allow-large",
        "run",
        "-q",
        "base",
    ]);
    assert!(ws.file("experiments/base.scale=3/pipeline.lock").exists());
    let r = ws.expect(&["--allow-large", "show", "base.vector"], 2);
    assert!(
        r.stderr
            .contains("--allow-large does not apply to `pipeline show`"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["--set", "base.scale=3", "exp", "list"], 2);
    assert!(
        r.stderr
            .contains("--set does not apply to `pipeline exp list`"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["--exp", "a", "metrics", "--exp", "b"], 2);
    assert!(r.stderr.contains("--exp given twice"), "{}", r.stderr);
}

/// `git check-ignore` of `paths` in `dir`: the ones git ignores.
fn git_ignored(dir: &Path, paths: &[&str]) -> Option<Vec<String>> {
    let init = Command::new("git")
        .args(["init", "-q"])
        .current_dir(dir)
        .output()
        .ok()?;
    if !init.status.success() {
        return None;
    }
    let out = Command::new("git")
        .arg("check-ignore")
        .args(paths)
        .current_dir(dir)
        .output()
        .ok()?;
    Some(
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .map(str::to_string)
            .collect(),
    )
}

#[test]
fn init_writes_a_gitignore_or_completes_one_once() {
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("fresh");
    pipeline().expect(dir.path(), &["init", "-q", "fresh"], 0);
    let ignore = std::fs::read_to_string(fresh.join(".gitignore")).unwrap();
    let paths = [
        "artifacts/objects/ab/cd",
        "experiments/eta=5/pipeline.lock",
        "mine.experiments/x/mine.lock",
        ".pipeline/config.yaml",
        ".pipeline.yaml.1234.tmp",
        "pipeline.yaml",
        "pipeline.lock",
        "results/report/report.md",
        "datasets/world.yaml",
    ];
    if let Some(ignored) = git_ignored(&fresh, &paths) {
        assert_eq!(ignored, paths[..5].to_vec(), "{ignore}");
    }

    let kept = dir.path().join("kept");
    std::fs::create_dir_all(&kept).unwrap();
    std::fs::write(kept.join(".gitignore"), "target\n/artifacts/").unwrap();
    pipeline().expect(dir.path(), &["init", "-q", "kept"], 0);
    let once = std::fs::read_to_string(kept.join(".gitignore")).unwrap();
    assert!(once.starts_with("target\n/artifacts/\n"), "{once}");
    assert_eq!(once.matches("/artifacts/").count(), 1, "{once}");
    for line in ["/experiments/", "/.pipeline/", "*.tmp"] {
        assert_eq!(
            once.lines().filter(|l| *l == line).count(),
            1,
            "{line}: {once}"
        );
    }
    pipeline().expect(dir.path(), &["init", "-q", "kept"], 0);
    assert_eq!(
        std::fs::read_to_string(kept.join(".gitignore")).unwrap(),
        once
    );
}

/// The schema, the shipped pipeline files and some broken ones, validated by Python's
/// `jsonschema` (an implementation of draft 2020-12 that is not ours). YAML is read here
/// (serde-saphyr) and handed over as JSON.
#[test]
#[ignore = "needs python3 with jsonschema (`python3 -m pip install jsonschema`); run with --ignored"]
fn every_shipped_pipeline_file_fits_the_schema_and_broken_ones_do_not() {
    let Some(py) = python3_with(&["jsonschema"]) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let schema = pipeline().expect(dir.path(), &["schema"], 0).stdout;
    std::fs::write(dir.path().join("schema.json"), &schema).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut good = vec![root.join("pipeline.yaml")];
    for entry in std::fs::read_dir(root.join("examples")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "yaml") {
            good.push(path);
        }
    }
    good.sort();
    assert!(good.len() >= 4, "{good:?}");
    let mut files: Vec<(String, String)> = good
        .iter()
        .map(|p| (p.display().to_string(), std::fs::read_to_string(p).unwrap()))
        .collect();
    let base = "version: 1\nseed: 1\nstages:\n  trials:\n    uses: simulate_trials\n    inputs: {world: datasets/world.yaml}\n";
    let bad = [
        ("unknown top-level key", format!("{base}stagse: {{}}\n")),
        (
            "unknown stage key",
            format!("{base}    parms: {{trials: 3}}\n"),
        ),
        (
            "unknown kind",
            base.replace("simulate_trials", "simulate_trails"),
        ),
        (
            "unknown param",
            format!("{base}    params: {{trails: 3}}\n"),
        ),
        (
            "param of the wrong type",
            format!("{base}    params: {{trials: many}}\n"),
        ),
        (
            "negative count",
            format!("{base}    params: {{trials: -3}}\n"),
        ),
        ("undeclared input", base.replace("{world:", "{wrld:")),
        ("no uses", base.replace("    uses: simulate_trials\n", "")),
    ];
    files.extend(
        bad.iter()
            .map(|(what, text)| (format!("bad: {what}"), text.clone())),
    );
    // A reference where a number goes is what the plan substitutes: it fits.
    files.push((
        "reference".into(),
        format!("{base}    params: {{trials: \"${{params.n}}\"}}\n"),
    ));
    let mut names = Vec::new();
    for (i, (name, text)) in files.iter().enumerate() {
        let value: serde_json::Value = serde_saphyr::from_str(text).unwrap();
        std::fs::write(dir.path().join(format!("{i}.json")), value.to_string()).unwrap();
        names.push(name.clone());
    }
    let script = r#"
import json, sys, jsonschema
schema = json.load(open(sys.argv[1]))
jsonschema.Draft202012Validator.check_schema(schema)
v = jsonschema.Draft202012Validator(schema)
for f in sys.argv[2:]:
    errors = list(v.iter_errors(json.load(open(f))))
    print("ok" if not errors else "invalid: " + errors[0].message.replace("\n", " "))
"#;
    let mut cmd = Command::new(py);
    cmd.arg("-c")
        .arg(script)
        .arg(dir.path().join("schema.json"));
    for i in 0..files.len() {
        cmd.arg(dir.path().join(format!("{i}.json")));
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let verdicts: Vec<&str> = stdout.lines().collect();
    assert_eq!(verdicts.len(), names.len(), "{stdout}");
    for (name, verdict) in names.iter().zip(&verdicts) {
        let expect_ok = !name.starts_with("bad: ");
        assert_eq!(verdict.starts_with("ok"), expect_ok, "{name}: {verdict}");
    }
}

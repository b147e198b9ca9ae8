//! End to end: the `command` kind runs any program in a scratch directory holding only its
//! declared inputs, caches and reruns like any stage, and fails clearly.

use crate::common::{Ws, workspace};
use testsupport::prerequisite::python3_with;

const SUM_PY: &str = r#"import json, os, sys
vec, out, scale = sys.argv[1], sys.argv[2], float(sys.argv[3])
with open(vec) as f:
    v = json.load(f)
here = sorted(os.path.join(d, f)[2:] for d, _, fs in os.walk(".") for f in fs)
with open(out, "w") as f:
    json.dump({"sum": sum(v) * scale, "seed": os.environ["PIPELINE_SEED"],
               "files": here, "my_var": os.environ.get("MY_VAR"),
               "home_is_scratch": os.environ["HOME"] == os.getcwd()}, f)
print("summed", len(v), "values")
"#;

fn pipeline(script_stage: &str) -> String {
    format!(
        r#"version: 1
seed: 3
params: {{n: 4}}
stages:
  base:
    uses: random_vector
    params: {{n: "${{params.n}}"}}
{script_stage}"#
    )
}

const SUM_STAGE: &str = r#"  total:
    uses: command
    run: python3 scripts/sum.py {inputs.vec} {outputs.total} {params.scale}
    inputs: {vec: base.vector, script: scripts/sum.py}
    outputs: {total: total.json}
    params: {scale: 2, timeout: 30s, env: [MY_VAR]}
"#;

fn ws() -> Ws {
    let w = workspace(&pipeline(SUM_STAGE));
    w.write("scripts/sum.py", SUM_PY);
    w
}

#[test]
#[ignore = "needs python3; run with --ignored"]
fn a_command_stage_runs_caches_and_reruns_when_its_script_changes() {
    if python3_with(&[]).is_none() {
        return;
    }
    let w = ws();
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 2);
    let out: serde_json::Value = serde_json::from_str(&w.read("results/total/total.json")).unwrap();
    let v: Vec<f64> = serde_json::from_str(&w.ok(&["show", "base.vector"]).stdout).unwrap();
    assert!((out["sum"].as_f64().unwrap() - 2.0 * v.iter().sum::<f64>()).abs() < 1e-12);
    // Only the declared inputs are in the scratch directory; HOME is it; MY_VAR is unset.
    assert_eq!(
        out["files"],
        serde_json::json!(["inputs/vec/vector.json", "scripts/sum.py"])
    );
    assert_eq!(out["home_is_scratch"], true);
    assert_eq!(out["my_var"], serde_json::Value::Null);
    let seed = r["instances"][1]["seed"].as_u64().unwrap();
    assert_eq!(
        out["seed"],
        seed.to_string(),
        "PIPELINE_SEED is the derived seed"
    );
    // The log is kept in the run record; the program is an input in the lock.
    let rec = &r["instances"][1];
    assert!(
        rec["log"].as_str().unwrap().contains("summed 4 values"),
        "{rec}"
    );
    let lock = w.read("pipeline.lock");
    assert!(lock.contains("      program: "), "{lock}");
    assert!(
        lock.contains(
            "\"run\":\"python3 scripts/sum.py {inputs.vec} {outputs.total} {params.scale}\""
        ),
        "{lock}"
    );
    // Cached.
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 0);
    // The script changes: it reruns, and status says why first.
    w.write("scripts/sum.py", &SUM_PY.replace("summed", "added"));
    let st = w.ok(&["status", "--why"]).stdout;
    assert!(st.contains("input `scripts/sum.py` changed"), "{st}");
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 1);
    // An environment variable it lists is part of the key (by digest; never in the lock).
    let r = w
        .cmd(&["--json", "run"])
        .env("MY_VAR", "secret-value")
        .output()
        .unwrap();
    assert!(r.status.success());
    let r: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    assert_eq!(r["executed"], 1);
    assert!(!w.read("pipeline.lock").contains("secret-value"));
    let out: serde_json::Value = serde_json::from_str(&w.read("results/total/total.json")).unwrap();
    assert_eq!(out["my_var"], "secret-value");
    // The lock is of that environment: without the variable it no longer matches.
    let v = w
        .cmd(&["verify"])
        .env("MY_VAR", "secret-value")
        .output()
        .unwrap();
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stderr));
    let r = w.expect(&["verify"], 1);
    assert!(
        r.stderr.contains("param `env.MY_VAR` changed"),
        "{}",
        r.stderr
    );
}

#[test]
#[ignore = "needs python3; run with --ignored"]
fn failures_name_the_cause_and_leave_no_artifact() {
    if python3_with(&[]).is_none() {
        return;
    }
    let cases: [(&str, &str, &str); 4] = [
        (
            "exit",
            r#"run: python3 -c "import sys; sys.stderr.write('bad input here\n'); sys.exit(3)""#,
            "exited with status 3; stderr ends:\nbad input here",
        ),
        (
            "timeout",
            "run: sleep 20\n    params: {timeout: 1s}",
            "ran past its timeout of 1 s",
        ),
        (
            "extra",
            r#"run: sh -c "echo 1 > outputs/o.txt; echo 2 > outputs/stray.txt""#,
            "undeclared output under outputs/: stray.txt",
        ),
        (
            "missing",
            "run: \"true\"",
            "did not write declared output `o` (outputs/o.txt)",
        ),
    ];
    for (name, run, needle) in cases {
        let stage = format!("  {name}:\n    uses: command\n    {run}\n    outputs: {{o: o.txt}}\n");
        let w = workspace(&pipeline(&stage));
        let r = w.expect(&["run"], 1);
        assert!(r.stderr.contains(needle), "{name}: {}", r.stderr);
        assert!(
            !w.file(&format!("results/{name}")).exists(),
            "{name}: no artifact"
        );
    }
    // Bad declarations are pipeline-file errors with positions.
    let w = workspace(&pipeline(
        "  c:\n    uses: command\n    outputs: {o: o.txt}\n",
    ));
    let r = w.expect(&["status"], 2);
    assert!(
        r.stderr
            .contains(":9:11: stage `c`: a `command` stage needs `run:`"),
        "{}",
        r.stderr
    );
    let w = workspace(&pipeline(
        "  c:\n    uses: command\n    run: nosuchprogram-xyz\n    outputs: {o: o.txt}\n",
    ));
    let r = w.expect(&["status"], 2);
    assert!(
        r.stderr
            .contains("program `nosuchprogram-xyz` not found on PATH"),
        "{}",
        r.stderr
    );
    let w = workspace(&pipeline("  c:\n    uses: combine\n    run: ls\n"));
    let r = w.expect(&["status"], 2);
    assert!(
        r.stderr.contains("`run:` is for `uses: command` stages"),
        "{}",
        r.stderr
    );
    let w = workspace(&pipeline(
        "  c:\n    uses: command\n    run: echo {params.nope}\n    outputs: {o: o.txt}\n",
    ));
    // Found when the plan is built (exit 2), before anything runs.
    let r = w.expect(&["run"], 2);
    assert!(
        r.stderr.contains("unknown placeholder `{params.nope}`"),
        "{}",
        r.stderr
    );
}

#[test]
fn every_command_reads_an_empty_stdin() {
    // Each child's stdin is a duplicate of one /dev/null: open, readable and empty, for the
    // first child and the ones after.
    let w = workspace(&pipeline(
        r#"  each:
    uses: command
    matrix: {k: [1, 2, 3]}
    shell: true
    run: "cat > {outputs.o}; echo {params.k} >> {outputs.o}"
    outputs: {o: o.txt}
    params: {k: "${matrix.k}", timeout: 30s}
"#,
    ));
    w.ok(&["run", "-j", "1"]);
    for k in 1..=3 {
        assert_eq!(
            w.ok(&["show", &format!("each[k={k}].o")]).stdout,
            format!("{k}\n")
        );
    }
}

#[test]
fn values_cannot_inject_arguments_and_shell_is_opt_in() {
    let w = workspace(&pipeline(
        r#"  safe:
    uses: command
    run: sh -c 'printf "%s" "$0" > outputs/o.txt' {params.v}
    outputs: {o: o.txt}
    params: {v: "x; touch /tmp/pipeline-injected-$$"}
  shelled:
    uses: command
    shell: true
    run: "echo {params.v} > {outputs.o}"
    outputs: {o: o.txt}
    params: {v: "a b; c"}
"#,
    ));
    w.ok(&["run"]);
    assert_eq!(
        w.read("results/safe/o.txt"),
        "x; touch /tmp/pipeline-injected-$$"
    );
    assert_eq!(
        w.read("results/shelled/o.txt"),
        "a b; c\n",
        "quoted as one word"
    );
}

#[test]
fn matrix_command_stages_and_a_nondeterministic_command_named_by_verify() {
    let w = workspace(&pipeline(
        r#"  each:
    uses: command
    matrix: {k: [1, 2, 3]}
    run: sh -c 'echo "[$0]" > outputs/v.json' {params.k}
    outputs: {v: v.json}
    params: {k: "${matrix.k}"}
  all:
    uses: combine
    params: {op: concat}
    inputs: {parts: each.v}
  noisy:
    uses: command
    run: sh -c 'date +%s%N > outputs/t.txt'
    outputs: {t: t.txt}
"#,
    ));
    w.ok(&["run", "-j", "2"]);
    assert_eq!(w.read("results/all/combined.json"), "[1.0,2.0,3.0]\n");
    let v = w.expect(&["--json", "verify", "--rerun"], 1).json();
    let first = &v["problems"][0];
    assert_eq!(first["stage"], "noisy", "{v}");
    assert_eq!(first["output"], "t", "{v}");
}

/// The example in the repository: a Python script over the Fig. 9 table of the stages the
/// example declares (10 trials per error rate), read as `fig9.csv`, the `fig9` stage's output.
#[test]
#[ignore = "needs python3; run with --ignored"]
fn the_example_script_stage_checks_the_published_fig9() {
    if python3_with(&[]).is_none() {
        return;
    }
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    for rel in [
        "examples/command.yaml",
        "examples/scripts/fig9_check.py",
        "datasets/world.yaml",
        "datasets/recycling/task.yaml",
        "datasets/recycling/demos.yaml",
        "datasets/paper/results.yaml",
    ] {
        let to = dir.path().join(rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(repo.join(rel), &to).unwrap();
    }
    let bin = crate::common::pipeline();
    let run = |args: &[&str]| {
        bin.command(dir.path(), &["-f", "examples/command.yaml"])
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&["run"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(
        dir.path()
            .join("examples/command.results/fig9_check/fig9_check.md"),
    )
    .unwrap();
    assert!(
        md.contains("| 0.15 | 10 |") && md.contains("<= 0.15: 2.67 %; above 2 %."),
        "{md}"
    );
    assert!(String::from_utf8_lossy(&run(&["run"]).stderr).contains("0 executed"));
    // The script is an input: an edit reruns it.
    let script = dir.path().join("examples/scripts/fig9_check.py");
    let text = std::fs::read_to_string(&script).unwrap();
    std::fs::write(
        &script,
        text.replace("checked by a Python script", "checked again"),
    )
    .unwrap();
    let o = run(&["run"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("1 executed"));
}

/// Pids of processes whose command line is exactly `argv`.
pub(crate) fn pids_running(argv: &[&str]) -> Vec<i32> {
    let want: Vec<u8> = argv
        .iter()
        .flat_map(|a| [a.as_bytes(), b"\0"].concat())
        .collect();
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        if std::fs::read(e.path().join("cmdline")).is_ok_and(|c| c == want) {
            out.push(pid);
        }
    }
    out
}

#[test]
fn ctrl_c_kills_the_command_and_every_process_it_started() {
    // The shell starts a background sleep and waits on another: three processes in the
    // command's group, none of which may outlive the interrupted run.
    let stage = "  slow:\n    uses: command\n    shell: true\n    run: \"sleep 987 & sleep 988; wait\"\n    outputs: {o: o.txt}\n";
    let w = workspace(&pipeline(stage));
    let mut child = w.cmd(&["run", "-q"]).spawn().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while pids_running(&["sleep", "988"]).is_empty() || pids_running(&["sleep", "987"]).is_empty() {
        assert!(
            std::time::Instant::now() < deadline,
            "the command's processes never started"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    // SAFETY: kill(2) on the child we spawned.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status:?}");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let left = loop {
        let left = [
            pids_running(&["sleep", "987"]),
            pids_running(&["sleep", "988"]),
        ]
        .concat();
        if left.is_empty() || std::time::Instant::now() > deadline {
            break left;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    for pid in &left {
        // SAFETY: clean up after a failure, so no sleep outlives the test.
        unsafe {
            libc::kill(*pid, libc::SIGKILL);
        }
    }
    assert!(left.is_empty(), "processes outlived the run: {left:?}");
    assert!(!w.file("results/slow").exists());
}

/// Stages reuse their worker's scratch directory, emptied between them: what one stage
/// leaves there (files, directories, a read-only file, a symlink to a directory outside,
/// which is removed and not followed, an input it rewrote) is never seen by the next, at
/// `-j 1` (instances run inline, one after the other) and at `-j 2`, while an input left
/// intact may be kept; the run leaves no scratch directory behind.
#[test]
fn a_stage_never_sees_what_the_stage_before_it_left_in_the_scratch_directory() {
    let tmp = tempfile::tempdir().unwrap();
    let outside = tempfile::tempdir().unwrap();
    std::fs::write(outside.path().join("sentinel"), "s").unwrap();
    let yaml = pipeline(&format!(
        r#"  prep:
    uses: command
    run: sh -c 'echo p > outputs/p.txt; touch prep_junk'
    outputs: {{p: p.txt}}
  each:
    uses: command
    matrix: {{k: [1, 2, 3, 4, 5]}}
    shell: true
    run: "l=$(find . | sort); c=$(cat data/in.txt inputs/after/p.txt); echo \"$l\" > {{outputs.list}}; echo \"$c\" >> {{outputs.list}}; touch junk_{{params.k}}; chmod 444 junk_{{params.k}}; mkdir -p .cache/d{{params.k}} inputs/more; echo x > .cache/d{{params.k}}/f; echo y > inputs/more/f; echo z > inputs/after/extra; ln -s {} escape_{{params.k}}; chmod u+w data/in.txt; echo t > data/in.txt; chmod 444 data/in.txt"
    inputs: {{after: prep.p, data: data/in.txt}}
    outputs: {{list: list.txt}}
    params: {{k: "${{matrix.k}}"}}
"#,
        outside.path().display()
    ));
    let bin = crate::common::pipeline()
        .with_env("PIPELINE_TEST_KINDS", "1")
        .with_env("TMPDIR", &tmp.path().display().to_string());
    let w = Ws::new(&bin, &yaml);
    w.write("data/in.txt", "in\n");
    let clean = "\
.
./data
./data/in.txt
./inputs
./inputs/after
./inputs/after/p.txt
./outputs
in
p
";
    for jobs in ["1", "2"] {
        w.ok(&["run", "-j", jobs, "--force", "prep", "--force", "each"]);
        for k in 1..=5 {
            let listed = w.ok(&["show", &format!("each[k={k}].list")]).stdout;
            assert_eq!(listed, clean, "-j {jobs}, k={k}");
        }
        let left: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n.to_string_lossy().starts_with("pipeline-command-"))
            .collect();
        assert!(left.is_empty(), "-j {jobs}: {left:?}");
    }
    assert!(outside.path().join("sentinel").exists());
}

//! Issue 28's rough edges, each on the real binary: what a newcomer met in the second hour
//! (a published copy read as data, messages that misled, figures, docs) and what the
//! workspace lock of `exp promote` / `exp rm` guarantees (issue 29: 14, 20, 21).

use crate::common::workspace;

/// A published result read back as a file: `total` publishes `results/total/combined.json`,
/// `copy` reads it. Written as a file path, the copy would be hashed before `total`
/// republishes it and an experiment would read the baseline's copy (issue 28, item 1).
fn reads_published(input: &str) -> String {
    format!(
        r#"version: 1
seed: 3
params: {{n: 3}}
stages:
  base:
    uses: random_vector
    params: {{n: "${{params.n}}"}}
  total:
    uses: combine
    params: {{op: concat}}
    inputs: {{parts: base.vector}}
  copy:
    uses: command
    run: cp {{inputs.table}} {{outputs.copy}}
    inputs: {{table: {input}}}
    outputs: {{copy: copy.json}}
"#
    )
}

#[test]
fn a_published_copy_is_refused_as_an_input_and_the_stage_output_is_named() {
    let w = workspace(&reads_published("results/total/combined.json"));
    // Before anything ran (no copy exists yet) and after (a stale one would be read).
    for _ in 0..2 {
        let e = w.expect(&["run"], 2).stderr;
        assert!(
            e.contains("pipeline.yaml:")
                && e.contains("stage `copy` input `table`")
                && e.contains("published copy under `results/`")
                && e.contains("write it as `total.combined`"),
            "{e}"
        );
        assert!(!w.file("results/copy").exists(), "nothing may run");
        w.write("results/total/combined.json", "[0]\n");
    }
    // An experiment's copy under experiments/ is refused the same way.
    let exp = reads_published("experiments/n=4/results/total/combined.json");
    std::fs::write(w.file("pipeline.yaml"), exp).unwrap();
    let e = w.expect(&["run"], 2).stderr;
    assert!(e.contains("published copy under `experiments/`"), "{e}");
}

#[test]
fn the_stage_output_reads_each_experiments_own_value() {
    let w = workspace(&reads_published("total.combined"));
    w.ok(&["run"]);
    assert_eq!(
        w.read("results/copy/copy.json"),
        w.read("results/total/combined.json")
    );
    w.ok(&["run", "--set", "params.n=4"]);
    let exp = |rel: &str| w.read(&format!("experiments/n=4/results/{rel}"));
    let copied: Vec<f64> = serde_json::from_str(&exp("copy/copy.json")).unwrap();
    assert_eq!(
        copied.len(),
        4,
        "the experiment's own total, not the baseline's"
    );
    assert_eq!(exp("copy/copy.json"), exp("total/combined.json"));
}

#[test]
fn another_pipelines_published_result_is_refused_with_the_way_out() {
    // The pattern examples/command.yaml used: a file in a subdirectory reading `../results`.
    let w = workspace(&reads_published("total.combined"));
    w.ok(&["run"]);
    let sub = reads_published("../results/total/combined.json");
    w.write("sub/other.yaml", &sub);
    let e = w.expect(&["-f", "sub/other.yaml", "run"], 2).stderr;
    assert!(
        e.contains("a result published by the pipeline in `..`")
            && e.contains("write the input as STAGE.OUTPUT"),
        "{e}"
    );
}

/// A nap whose length is a shared param, and a published result after it.
const NAP: &str = r#"version: 1
seed: 3
params:
  ms: 2500
stages:
  nap:
    uses: sleep
    params: {ms: "${params.ms}"}
  v:
    uses: random_vector
    params: {n: 2}
  total:
    uses: combine
    params: {op: concat}
    inputs: {parts: v.vector}
"#;

/// Starts `args` in `w` once the workspace lock is free, and returns it once it holds it.
fn holding_the_lock(w: &crate::common::Ws, args: &[&str]) -> std::process::Child {
    let child = w
        .cmd(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The lock file keeps the last holder's text after it is gone: wait for this child's.
    let me = format!("pid {} (", child.id());
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(w.file("artifacts/lock"))
        .unwrap_or_default()
        .starts_with(&me)
    {
        assert!(t0.elapsed().as_secs() < 30, "the run never took the lock");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child
}

#[test]
fn exp_promote_waits_for_a_running_baseline_instead_of_being_overwritten() {
    let w = workspace(NAP);
    w.ok(&["run", "--set", "params.ms=0"]);
    let run = holding_the_lock(&w, &["run"]);
    let promote = w.expect(&["exp", "promote", "ms=0"], 0);
    assert!(promote.stderr.contains("waiting"), "{}", promote.stderr);
    let run = run.wait_with_output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // The promote came last: the file, its lock and results/ all say ms = 0.
    assert!(w.read("pipeline.yaml").contains("  ms: 0\n"));
    w.ok(&["verify"]);
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 0, "{r}");
}

#[test]
fn a_run_planned_before_a_promote_took_the_lock_refuses_to_write_the_old_file() {
    let w = workspace(NAP);
    w.ok(&["run", "--set", "params.ms=0"]);
    // A long experiment run holds the lock; a baseline run and a promote queue behind it.
    let long = holding_the_lock(&w, &["run", "--set", "params.ms=2600"]);
    let queued = w
        .cmd(&["run"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let promote = w.cmd(&["exp", "promote", "ms=0"]).output().unwrap();
    let (long, queued) = (
        long.wait_with_output().unwrap(),
        queued.wait_with_output().unwrap(),
    );
    assert!(long.status.success() && promote.status.success());
    let queued_err = String::from_utf8_lossy(&queued.stderr);
    // Whichever of the two got the lock first, the baseline describes the promoted file.
    if !queued.status.success() {
        assert!(
            queued_err.contains("changed while this run waited"),
            "{queued_err}"
        );
    }
    assert!(w.read("pipeline.yaml").contains("  ms: 0\n"));
    w.ok(&["verify"]);
}

#[test]
fn exp_rm_waits_for_a_run_of_the_experiment_instead_of_being_undone() {
    let w = workspace(NAP);
    let run = holding_the_lock(&w, &["run", "--set", "params.ms=2000"]);
    let rm = w.expect(&["exp", "rm", "ms=2000"], 0);
    assert!(rm.stderr.contains("waiting"), "{}", rm.stderr);
    assert!(run.wait_with_output().unwrap().status.success());
    assert!(
        !w.file("experiments/ms=2000").exists(),
        "the run recreated it"
    );
    let list = w.ok(&["--json", "exp", "list"]).stdout;
    assert!(!list.contains("ms=2000"), "{list}");
}

/// Many published files, so that a promote takes long enough to be killed in the middle.
fn wide() -> String {
    let mut p = String::from("version: 1\nseed: 3\nparams:\n  n: 2\nstages:\n");
    for i in 0..40 {
        p += &format!(
            "  v{i}:\n    uses: random_vector\n    params: {{n: \"${{params.n}}\", scale: {}}}\n  c{i}:\n    uses: combine\n    params: {{op: concat}}\n    inputs: {{parts: v{i}.vector}}\n",
            i + 1
        );
    }
    p
}

#[test]
fn a_promote_killed_at_any_moment_is_finished_by_the_next_run() {
    let promoted = workspace(&wide());
    promoted.ok(&["run", "--set", "params.n=3"]);
    promoted.ok(&["exp", "promote", "n=3"]);
    let want_lock = promoted.read("pipeline.lock");
    for delay_us in [0u64, 500, 1500, 3000, 6000, 12000] {
        let w = workspace(&wide());
        w.ok(&["run"]);
        w.ok(&["run", "--set", "params.n=3"]);
        let mut child = w.cmd(&["-q", "exp", "promote", "n=3"]).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_micros(delay_us));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        // A stray temp file as a publish killed before its rename leaves it, with the mark
        // the publish made before its first write.
        w.write("results/c0/.pipeline-tmp-killed", "part");
        w.write("artifacts/publishing", "results\n");
        let v = w.run(&["--json", "verify"]).json();
        let text = v.to_string();
        assert!(
            text.contains("stray temp file results/c0/.pipeline-tmp-killed"),
            "{text}"
        );
        let r = w.ok(&["run"]);
        assert!(
            r.stderr
                .contains("removed 1 temp file(s) an interrupted write left under results/"),
            "{}",
            r.stderr
        );
        assert!(!w.file("results/c0/.pipeline-tmp-killed").exists());
        assert!(!w.file("artifacts/publishing").exists());
        w.ok(&["verify"]);
        // Finished (or never begun: then the baseline is untouched and the promote can run).
        if w.read("pipeline.lock") != want_lock {
            assert!(
                w.read("pipeline.yaml").contains("  n: 2\n"),
                "{delay_us} us"
            );
            w.ok(&["exp", "promote", "n=3"]);
        }
        assert_eq!(
            w.read("pipeline.lock"),
            want_lock,
            "killed after {delay_us} us"
        );
        assert_eq!(w.read("pipeline.yaml"), promoted.read("pipeline.yaml"));
        for i in 0..40 {
            let rel = format!("results/c{i}/combined.json");
            assert_eq!(
                w.read(&rel),
                promoted.read(&rel),
                "{rel} after {delay_us} us"
            );
        }
    }
}

#[test]
fn a_missing_network_file_is_called_missing() {
    let w = workspace(&reads_published("total.combined"));
    let e = w
        .expect(&["query", "--network", "nope.bif", "--target", "x"], 2)
        .stderr;
    assert!(
        e.contains("--network nope.bif: no such file") && e.contains("no stage `nope`"),
        "{e}"
    );
}

#[test]
fn a_missing_data_file_names_the_os_error_once() {
    let w = workspace(&reads_published("total.combined"));
    let e = w
        .expect(&["learn", "--data", "nope.csv", "-o", "out.bif"], 2)
        .stderr;
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
    assert!(e.contains("nope.csv"), "{e}");
}

#[test]
fn yaml_mistakes_are_reported_where_they_are_in_plain_words() {
    let w = workspace(
        "version: 1\nseed: 3\nstages:\n  a:\n    uses: random_vector\n    params: {n: 2}\n  a:\n    uses: random_vector\n",
    );
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("pipeline.yaml:7:3: duplicate key `a`: a mapping names each key once")
            && !e.contains("DuplicateKeyPolicy"),
        "{e}"
    );
    // The library notices this tab at the end of line 5; the tab is on line 6.
    let tab = "version: 1\nseed: 3\nstages:\n  a:\n    uses: random_vector\n\tparams: {n: 2}\n";
    std::fs::write(w.file("pipeline.yaml"), tab).unwrap();
    let e = w.expect(&["run"], 2).stderr;
    assert!(
        e.contains("pipeline.yaml:6:1: a tab in the indentation; YAML indents with spaces only"),
        "{e}"
    );
}

#[test]
fn a_fresh_init_lists_the_baseline_as_not_run_here() {
    let dir = tempfile::tempdir().unwrap();
    let bin = crate::common::pipeline();
    assert_eq!(bin.run(dir.path(), &["init", "paper"]).code, 0);
    let paper = dir.path().join("paper");
    let rows = bin.expect(&paper, &["--json", "exp", "list"], 0).json();
    let baseline = &rows.as_array().expect("rows")[0];
    assert_eq!(baseline["name"], "baseline", "{rows}");
    assert_eq!(baseline["state"], "not run here", "{rows}");
    let m = bin.expect(&paper, &["metrics"], 0).stderr;
    assert!(
        !m.contains("restores them)") && m.contains("computes them"),
        "{m}"
    );
}

#[test]
fn status_why_counts_a_long_list_of_sources_and_names_the_first_few() {
    let w = workspace(
        r#"version: 1
seed: 3
params: {n: 2}
stages:
  base:
    uses: random_vector
    params: {n: "${params.n}"}
  all:
    uses: combine
    params: {op: concat}
    inputs: {parts: experiments.s.base.vector}
experiments:
  s:
    grid:
      seed: {range: [1, 21]}
"#,
    );
    w.ok(&["run"]);
    let text = std::fs::read_to_string(w.file("pipeline.yaml")).unwrap();
    std::fs::write(w.file("pipeline.yaml"), text.replace("{n: 2}", "{n: 3}")).unwrap();
    let out = w.ok(&["status", "--why"]).stdout;
    let longest = out.lines().map(str::len).max().unwrap_or(0);
    assert!(longest < 200, "a line of {longest} characters:\n{out}");
    assert!(
        out.contains("waits for 20 stages: ") && out.contains("… and 17 more"),
        "{out}"
    );
}

#[test]
fn a_run_of_another_directorys_pipeline_file_prints_paths_from_here() {
    let w = workspace("version: 1\nseed: 1\nstages: {}\n");
    w.write(
        "examples/other.yaml",
        "version: 1\nseed: 3\nstages:\n  base:\n    uses: random_vector\n    params: {n: 2}\n  total:\n    uses: combine\n    params: {op: concat}\n    inputs: {parts: base.vector}\n",
    );
    let e = w.ok(&["-f", "examples/other.yaml", "run"]).stderr;
    assert!(
        e.contains("under examples/other.results/") && e.contains("examples/other.lock updated"),
        "{e}"
    );
    assert!(
        w.file("examples/other.results/total/combined.json")
            .is_file()
    );
}

#[test]
fn the_default_archive_is_ignored_by_git_in_the_repository() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let ignore = std::fs::read_to_string(repo.join(".gitignore")).unwrap();
    let archive = crate::common::pipeline()
        .expect(repo, &["archive", "--help"], 0)
        .stdout;
    assert!(
        archive.contains("<pipeline stem>.mcap in the workspace"),
        "{archive}"
    );
    assert!(ignore.lines().any(|l| l == "/pipeline.mcap"), "{ignore}");
}

#[test]
fn an_experiment_that_was_never_run_is_an_error_with_the_way_to_run_it() {
    let w = workspace(&reads_published("total.combined"));
    w.ok(&["run", "--set", "params.n=4"]);
    for cmd in ["status", "verify", "show"] {
        let mut args = vec![cmd, "--exp", "n=5"];
        if cmd == "show" {
            args.push("total");
        }
        let e = w.expect(&args, 2).stderr;
        assert!(
            e.contains("no experiment `n=5` (did you mean `n=4`?)")
                && e.contains("pipeline run --exp n=5 --set KEY=VALUE"),
            "{cmd}: {e}"
        );
    }
    w.ok(&["status", "--exp", "n=4"]);
}

#[test]
fn heat_maps_of_two_aggregates_are_two_files() {
    let w = workspace(
        r#"version: 1
seed: 3
params: {scale: 1}
stages:
  base:
    uses: random_vector
    params: {n: 3, scale: "${params.scale}"}
experiments:
  grid:
    grid:
      params.scale: [1, 2]
      seed: {range: [1, 4]}
    metrics: [base.sum]
"#,
    );
    w.ok(&["exp", "run", "grid"]);
    w.ok(&["exp", "plot", "grid", "--metric", "base.sum"]);
    let mean = w.read("experiments/grid/heatmap-base.sum.md");
    w.ok(&[
        "exp",
        "plot",
        "grid",
        "--metric",
        "base.sum",
        "--aggregate",
        "max",
    ]);
    let max = w.read("experiments/grid/heatmap-base.sum-max.md");
    assert_eq!(
        w.read("experiments/grid/heatmap-base.sum.md"),
        mean,
        "the mean's stays"
    );
    assert_ne!(mean, max);
}

#[test]
fn a_set_key_that_names_a_shared_param_or_a_stage_says_how_to_write_it() {
    let ws = crate::common::basic();
    let r = ws.expect(&["status", "--set", "n=5"], 2);
    assert!(
        r.stderr
            .contains("--set n=5: `n` is a shared param: write --set params.n=5"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["status", "--set", "base=5"], 2);
    assert!(
        r.stderr
            .contains("`base` is a stage: write --set base.PARAM=VALUE"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["status", "--set", "nope=5"], 2);
    assert!(r.stderr.contains("key must be params.NAME"), "{}", r.stderr);
}

#[test]
fn a_temp_file_under_results_without_a_publishing_mark_is_reported_and_left_to_its_maker() {
    let w = workspace(
        "version: 1\nseed: 3\nstages:\n  v:\n    uses: random_vector\n    params: {n: 2}\n",
    );
    w.ok(&["run"]);
    // Not a publish's (no mark): the run does not look for it, `verify` finds it.
    w.write("results/v/.pipeline-tmp-mine", "part");
    let r = w.ok(&["run"]);
    assert!(!r.stderr.contains("temp file"), "{}", r.stderr);
    assert!(w.file("results/v/.pipeline-tmp-mine").exists());
    let v = w.run(&["--json", "verify"]).json().to_string();
    assert!(
        v.contains(
            "stray temp file results/v/.pipeline-tmp-mine, left by an interrupted write; remove it"
        ),
        "{v}"
    );
    // With the mark a killed publish leaves, the next run removes it.
    w.write("artifacts/publishing", "results\n");
    let v = w.run(&["--json", "verify"]).json().to_string();
    assert!(v.contains("the next `pipeline run` removes it"), "{v}");
    let r = w.ok(&["run"]);
    assert!(r.stderr.contains("removed 1 temp file(s)"), "{}", r.stderr);
    assert!(!w.file("results/v/.pipeline-tmp-mine").exists());
    w.ok(&["verify"]);
}

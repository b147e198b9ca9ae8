//! End to end: every kind of bad input gives a clear message and exit code 2 (or 1 for a
//! failing stage), and nothing is written.

use crate::common::{basic, workspace};

fn bad(pipeline: &str, expected: &[&str]) {
    let ws = workspace(pipeline);
    let r = ws.expect(&["run"], 2);
    for e in expected {
        assert!(r.stderr.contains(e), "expected `{e}` in:\n{}", r.stderr);
    }
    assert!(
        !ws.file("pipeline.lock").exists(),
        "a bad pipeline must not write a lock"
    );
}

const HEAD: &str = "version: 1\nseed: 1\nstages:\n";

#[test]
fn yaml_syntax_error_has_file_line_column() {
    bad(
        &format!("{HEAD}  a:\n    uses: random_vector\n    params: {{n: [1, 2}}\n"),
        &["pipeline.yaml:6:"],
    );
}

#[test]
fn unknown_keys_are_named_with_their_position() {
    bad(
        &format!("{HEAD}  a:\n    uses: random_vector\n    parms: {{n: 1}}\n"),
        &["pipeline.yaml:6:5:", "unknown field `parms`", "`params`"],
    );
    bad(
        "version: 1\nseed: 1\nstagse: {}\n",
        &["pipeline.yaml:3:1:", "unknown field `stagse`"],
    );
}

#[test]
fn unknown_kind_suggests_the_nearest() {
    bad(
        &format!("{HEAD}  a:\n    uses: random_vectr\n    params: {{n: 1}}\n"),
        &[
            "pipeline.yaml:5:11:",
            "unknown stage kind `random_vectr`",
            "did you mean `random_vector`",
        ],
    );
}

#[test]
fn a_param_that_does_not_fit_names_stage_param_and_type() {
    bad(
        &format!("{HEAD}  a:\n    uses: random_vector\n    params: {{n: lots}}\n"),
        &[
            "pipeline.yaml:6:",
            "stage `a`",
            "param `n`",
            "expected usize",
        ],
    );
    bad(
        &format!("{HEAD}  a:\n    uses: random_vector\n    params: {{n: 1, scal: 2}}\n"),
        &["stage `a`", "unknown field `scal`", "`scale`"],
    );
    bad(
        &format!("{HEAD}  a:\n    uses: random_vector\n    params: {{}}\n"),
        &["stage `a`", "missing field `n`"],
    );
}

#[test]
fn a_matrix_instance_with_a_bad_param_is_named() {
    let p = format!(
        "{HEAD}  a:\n    uses: random_vector\n    matrix:\n      n: [1, -2]\n    params: {{n: \"${{matrix.n}}\"}}\n"
    );
    bad(&p, &["instance `a[n=-2]`", "param `n`"]);
}

#[test]
fn references_to_missing_stages_outputs_and_params() {
    let rv = "  a:\n    uses: random_vector\n    params: {n: 1}\n";
    bad(
        &format!(
            "{HEAD}{rv}  b:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{parts: aa.vector}}\n"
        ),
        &["no stage `aa`", "did you mean `a`"],
    );
    bad(
        &format!(
            "{HEAD}{rv}  b:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{parts: a.vectr}}\n"
        ),
        &["has no output `vectr`", "`vector`"],
    );
    bad(
        &format!("{HEAD}  a:\n    uses: random_vector\n    params: {{n: \"${{params.m}}\"}}\n"),
        &["unknown reference `${params.m}`"],
    );
    bad(
        &format!(
            "{HEAD}{rv}  b:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{prts: a.vector}}\n"
        ),
        &["has no input `prts`", "`parts`"],
    );
    bad(
        &format!("{HEAD}{rv}  b:\n    uses: combine\n    params: {{op: sum}}\n"),
        &["required input `parts`"],
    );
}

#[test]
fn a_cycle_is_printed() {
    let p = format!(
        "{HEAD}  a:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{parts: b.combined}}\n  b:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{parts: a.combined}}\n"
    );
    let ws = workspace(&p);
    let r = ws.expect(&["run"], 2);
    assert!(
        r.stderr.contains("cycle: a -> b -> a") || r.stderr.contains("cycle: b -> a -> b"),
        "{}",
        r.stderr
    );
}

#[test]
fn duplicate_names_are_errors() {
    bad(
        &format!(
            "{HEAD}  a:\n    uses: random_vector\n    params: {{n: 1}}\n  a:\n    uses: random_vector\n    params: {{n: 2}}\n"
        ),
        &["pipeline.yaml:7:", "duplicate"],
    );
}

#[test]
fn a_matrix_stage_wired_to_a_single_input_says_to_use_many() {
    let p = format!(
        "{HEAD}  a:\n    uses: random_vector\n    matrix: {{t: [1, 2]}}\n    params: {{n: 2}}\n  b:\n    uses: random_vector\n    params: {{n: 2}}\n    inputs: {{offset: a.vector}}\n"
    );
    bad(&p, &["matrix stage", "`many` input"]);
}

#[test]
fn stage_names_cannot_be_paths() {
    bad(
        &format!("{HEAD}  ../evil:\n    uses: random_vector\n    params: {{n: 1}}\n"),
        &["stage name `../evil` must match"],
    );
}

#[test]
fn unreadable_input_file_is_named() {
    let ws = basic();
    std::fs::remove_file(ws.file("data/offset.json")).unwrap();
    let r = ws.expect(&["run"], 2);
    // The path is the shared param `offset_file`: the error points at where it is set.
    assert!(
        r.stderr.contains(
            "pipeline.yaml:5:16: params.offset_file: cannot read file `data/offset.json`"
        ) && r.stderr.contains("stage `base` input `offset` reads it"),
        "{}",
        r.stderr
    );
}

#[test]
fn set_on_a_missing_key_names_the_valid_ones() {
    let ws = basic();
    let r = ws.expect(&["--set", "params.m=4", "run"], 2);
    assert!(
        r.stderr.contains("no shared param `m`")
            && r.stderr.contains("`n`")
            && r.stderr.contains("`offset_file`"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["--set", "bse.scale=4", "run"], 2);
    assert!(
        r.stderr.contains("no stage `bse`") && r.stderr.contains("did you mean `base`"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["--set", "base.scal=4", "run"], 2);
    assert!(
        r.stderr.contains("unknown field `scal`") && r.stderr.contains("--set"),
        "{}",
        r.stderr
    );
    let r = ws.expect(&["--set", "base.n=abc", "run"], 2);
    assert!(r.stderr.contains("param `n`"), "{}", r.stderr);
}

#[test]
fn unknown_target_is_usage_error() {
    let ws = basic();
    let r = ws.expect(&["run", "totl"], 2);
    assert!(
        r.stderr.contains("no stage `totl`") && r.stderr.contains("did you mean `total`"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_failing_stage_is_named_leaves_no_artifact_and_keeps_the_others() {
    let p = "version: 1\nseed: 1\nstages:\n  good:\n    uses: random_vector\n    params: {n: 2}\n  bad:\n    uses: fail\n    params: {message: \"deliberate failure\"}\n  after:\n    uses: sleep\n    params: {ms: 0}\n    inputs: {after: bad.never}\n";
    let ws = workspace(p);
    let r = ws.expect(&["run"], 1);
    assert!(
        r.stderr.contains("stage bad failed: deliberate failure"),
        "{}",
        r.stderr
    );
    assert!(
        r.stderr.contains("skipped") && r.stderr.contains("after"),
        "{}",
        r.stderr
    );
    let lock = ws.read("pipeline.lock");
    assert!(
        lock.contains("  good:") && !lock.contains("  bad:") && !lock.contains("  after:"),
        "{lock}"
    );
    assert!(!ws.file("results/bad").exists());
    // The good stage's artifact is kept: the next run finds it cached.
    let r = ws.expect(&["--json", "run", "good"], 0);
    assert_eq!(r.json()["cached"], 1);
}

#[test]
fn a_bad_pipeline_file_path_is_reported() {
    let ws = basic();
    let r = ws.expect(&["-f", "nope.yaml", "run"], 2);
    assert!(
        r.stderr.contains("nope.yaml") && r.stderr.contains("cannot read pipeline file"),
        "{}",
        r.stderr
    );
}

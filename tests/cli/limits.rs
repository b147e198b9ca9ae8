//! End to end: sizes that scale memory or time are bounded at plan time (with the field, the
//! value, the limit and the estimated cost, and `--allow-large` to lift them), params out of
//! range are refused before anything runs (exit 2, one message per problem), non-finite
//! results are errors, and messages name what people wrote rather than internals.

use crate::common::{Run, Ws, paper, workspace};

/// The command was refused at plan time: exit 2, nothing computed, no lock written or
/// changed (`pipeline init` writes the paper's lock), no experiment recorded.
fn refused(ws: &Ws, args: &[&str]) -> Run {
    let lock = std::fs::read(ws.file("pipeline.lock")).ok();
    let r = ws.expect(args, 2);
    assert!(
        ws.objects().is_empty(),
        "nothing may run before a plan-time refusal: {:?}",
        ws.objects()
    );
    assert_eq!(std::fs::read(ws.file("pipeline.lock")).ok(), lock);
    assert!(
        !ws.file("experiments").exists(),
        "no experiment may be recorded"
    );
    r
}

fn has(r: &Run, parts: &[&str]) {
    for p in parts {
        assert!(r.stderr.contains(p), "expected `{p}` in:\n{}", r.stderr);
    }
}

/// Lines of stderr that contain `needle`.
fn lines_with(r: &Run, needle: &str) -> usize {
    r.stderr.lines().filter(|l| l.contains(needle)).count()
}

#[test]
fn huge_sizes_in_the_paper_are_refused_with_field_value_limit_and_cost() {
    let ws = paper();
    let r = refused(&ws, &["run", "--set", "trials.trials=1000000000000"]);
    has(
        &r,
        &[
            "stage `trials`",
            "param `trials`",
            "1,000,000,000,000 is over the limit of 1,000,000",
            "TiB of trials in memory",
            "--allow-large",
        ],
    );
    assert!(!r.stderr.contains("memory allocation"), "{}", r.stderr);

    let r = refused(
        &ws,
        &["run", "--set", "affordances.mcmc.steps=1000000000000000"],
    );
    has(
        &r,
        &[
            "param `mcmc.steps`",
            "1,000,000,000,000,000 is over the limit of 10,000,000",
            "of sampling",
        ],
    );

    let r = refused(&ws, &["run", "--set", "discretize.k.ObjVel=1000000000"]);
    has(
        &r,
        &[
            "param `k.ObjVel`",
            "1,000,000,000 is over the limit of 1,000",
        ],
    );

    let r = refused(&ws, &["run", "--set", "params.steps=1000000000000000"]);
    // One line per stage that runs BIRL, however many matrix instances it has.
    assert_eq!(lines_with(&r, "stage `fig9_trial` "), 1, "{}", r.stderr);
    has(
        &r,
        &[
            "all 1,100 instances",
            "param `steps`",
            "over the limit of 10,000,000",
        ],
    );
}

#[test]
fn allow_large_lifts_size_limits_but_not_ranges() {
    let ws = paper();
    // Planning only (`status`): the limit is lifted, nothing is computed.
    ws.expect(
        &["status", "--allow-large", "--set", "trials.trials=2000000"],
        0,
    );
    refused(&ws, &["status", "--set", "trials.trials=2000000"]);
    let r = refused(&ws, &["status", "--allow-large", "--set", "params.gamma=1"]);
    has(&r, &["param `gamma`", "[0, 1)"]);
}

#[test]
fn range_errors_are_found_at_plan_time_once_per_problem() {
    let ws = paper();
    let r = refused(
        &ws,
        &["run", "--set", "params.gamma=1", "--set", "params.delta=0"],
    );
    has(
        &r,
        &[
            "stage `table1` (kind `table1`): param `gamma`: gamma must be a number in [0, 1), got 1",
            "stage `fig9_trial` (all 1,100 instances) (kind `fig9_trial`): param `gamma`",
            "param `delta`: 0: expected a finite number > 0",
        ],
    );
    // Each BIRL stage reports each problem once: table1, undemonstrated, imitate,
    // experimentation_run, experimentation_network_run, fig9_trial, fig9_confusion_trial,
    // held_out, and the three-slot task's table1_3 and fig9_trial_3.
    assert_eq!(lines_with(&r, "param `gamma`"), 10, "{}", r.stderr);
    assert_eq!(lines_with(&r, "param `delta`"), 10, "{}", r.stderr);

    // A bad value on a matrix axis: reported once, naming how many instances have it.
    let r = refused(
        &ws,
        &["run", "--set", "fig9_trial.matrix.error_rate=[0.1, 2]"],
    );
    assert_eq!(lines_with(&r, "error_rate"), 1, "{}", r.stderr);
    has(
        &r,
        &[
            "stage `fig9_trial` (100 of 200 instances, e.g. `fig9_trial[error_rate=2,trial=0]`)",
            "param `error_rate`: 2: expected a probability in [0, 1]",
        ],
    );
}

#[test]
fn a_bad_structure_is_refused_before_the_trials_are_simulated() {
    let ws = paper();
    let r = refused(
        &ws,
        &[
            "run",
            "--set",
            "affordances.structure=[[Action, HandVel], [HandVel, Action]]",
        ],
    );
    has(
        &r,
        &[
            "stage `affordances`",
            "param `structure`",
            "Action->HandVel, HandVel->Action",
            "cycle",
        ],
    );
    let r = refused(
        &ws,
        &["run", "--set", "affordances.structure=[[Action, HandVell]]"],
    );
    has(&r, &["unknown variable 'HandVell'", "HandVel"]);
}

#[test]
fn a_huge_matrix_is_refused_before_it_is_expanded() {
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  a:\n    uses: random_vector\n    matrix:\n      x: {range: [0, 10000]}\n      y: {range: [0, 10000]}\n    params: {n: 1}\n",
    );
    let r = refused(&ws, &["status"]);
    has(
        &r,
        &[
            "pipeline.yaml:7:7:",
            "stage `a` matrix: 100,000,000 instances (x 10,000 x y 10,000)",
            "over the limit of 100,000 per stage",
            "GiB",
            "--allow-large",
        ],
    );
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  a:\n    uses: random_vector\n    params: {n: 1000000000000}\n",
    );
    let r = refused(&ws, &["run"]);
    has(&r, &["param `n`", "over the limit of 100,000,000"]);
}

#[test]
fn job_counts_are_checked() {
    let ws = crate::common::basic();
    let r = refused(&ws, &["run", "-j", "0"]);
    has(&r, &["0 parallel jobs would run nothing", "1 to 1024"]);
    let r = refused(&ws, &["run", "-j", "1000000"]);
    has(
        &r,
        &["1000000 parallel jobs is over the limit of 1024", "cores"],
    );
    assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
    refused(&ws, &["verify", "--rerun", "-j", "0"]);
}

const TWO_STATES: &str =
    r#"{"p": [[[0.9, 0.1], [0.1, 0.9]], [[0.1, 0.9], [0.9, 0.1]]], "steps": 200, "seed": 7"#;

#[test]
fn birl_refuses_endless_chains_and_non_finite_results() {
    let ws = workspace("");
    ws.write("demos.json", "[[0, 0], [1, 0], [0, 0]]\n");
    ws.write(
        "huge.json",
        &format!(
            "{}, \"steps\": 1000000000000000}}",
            &TWO_STATES.replace(r#", "steps": 200"#, "")
        ),
    );
    let r = ws.expect(&["birl", "--mdp", "huge.json", "--demos", "demos.json"], 2);
    has(
        &r,
        &[
            "huge.json",
            "`steps` = 1,000,000,000,000,000 is over the limit of 10,000,000",
            "--allow-large",
        ],
    );
    ws.write("eta.json", &format!("{TWO_STATES}, \"eta\": 1e308}}"));
    let r = ws.run(&["birl", "--mdp", "eta.json", "--demos", "demos.json"]);
    assert_ne!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    has(&r, &["eta.json", "not a finite number", "eta = 1e308"]);
    assert!(!r.stdout.contains("NaN"), "{}", r.stdout);
    // The same files with a sane eta work.
    ws.write("ok.json", &format!("{TWO_STATES}, \"eta\": 5}}"));
    ws.ok(&["birl", "--mdp", "ok.json", "--demos", "demos.json"]);
}

/// A BIF with `n` binary variables X0..X{n-1}; X0's block names all others as parents.
fn wide_bif(n: usize) -> String {
    let mut s = String::from("network wide {\n}\n");
    for i in 0..n {
        s += &format!("variable X{i} {{\n  type discrete [ 2 ] {{ a, b }};\n}}\n");
    }
    let parents: Vec<String> = (1..n).map(|i| format!("X{i}")).collect();
    s += &format!(
        "probability ( X0 | {} ) {{\n  default 0.5, 0.5;\n}}\n",
        parents.join(", ")
    );
    for i in 1..n {
        s += &format!("probability ( X{i} ) {{\n  table 0.5, 0.5;\n}}\n");
    }
    s
}

#[test]
fn bif_tables_are_bounded_and_cycles_and_self_parents_are_named() {
    let ws = workspace("");
    ws.write("wide.bif", &wide_bif(41));
    let r = ws.expect(&["query", "--network", "wide.bif", "--target", "X0"], 2);
    // Line 126: after 41 variable blocks of 3 lines and the 2-line network block.
    has(
        &r,
        &[
            "wide.bif, line 126",
            "the table of 'X0' with its 40 parents would have 2.199e12 cells",
            "at most 16777216 cells",
        ],
    );
    // A narrow one still works.
    ws.write("narrow.bif", &wide_bif(4));
    ws.ok(&["query", "--network", "narrow.bif", "--target", "X0"]);

    let two = "network c {\n}\nvariable A {\n  type discrete [ 2 ] { a, b };\n}\nvariable B {\n  type discrete [ 2 ] { a, b };\n}\n";
    ws.write(
        "cycle.bif",
        &format!("{two}probability ( A | B ) {{\n  default 0.5, 0.5;\n}}\nprobability ( B | A ) {{\n  default 0.5, 0.5;\n}}\n"),
    );
    let r = ws.expect(&["query", "--network", "cycle.bif", "--target", "A"], 2);
    assert!(
        r.stderr.contains("directed cycle: A -> B -> A")
            || r.stderr.contains("directed cycle: B -> A -> B"),
        "{}",
        r.stderr
    );
    ws.write(
        "self.bif",
        &format!("{two}probability ( A | A ) {{\n  default 0.5, 0.5;\n}}\nprobability ( B ) {{\n  table 0.5, 0.5;\n}}\n"),
    );
    let r = ws.expect(&["query", "--network", "self.bif", "--target", "A"], 2);
    has(&r, &["self.bif, line 9", "'A' is listed as its own parent"]);
    assert!(!r.stderr.contains("index"), "{}", r.stderr);
}

#[test]
fn messages_name_what_was_written() {
    let ws = crate::common::basic();
    // A --set value that opens a flow list but does not close it.
    let r = refused(&ws, &["run", "--set", "params.eta=[1,"]);
    has(&r, &["--set params.eta=[1,", "is not valid YAML"]);

    // An input that is neither a source nor a list of them.
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  a:\n    uses: random_vector\n    params: {n: 1}\n    inputs: {offset: {x: 1}}\n",
    );
    let r = refused(&ws, &["run"]);
    has(
        &r,
        &[
            "pipeline.yaml:7:",
            "an input source: STAGE.OUTPUT, a file path",
        ],
    );
    assert!(!r.stderr.contains("untagged"), "{}", r.stderr);

    // A reference inside a shared param, or in a remote's URL, is not taken literally.
    let ws = workspace(
        "version: 1\nseed: 1\nparams:\n  f: ${env.HOME}/x.json\nstages:\n  a:\n    uses: random_vector\n    params: {n: 3}\n    inputs:\n      offset: ${params.f}\n",
    );
    let r = refused(&ws, &["run"]);
    has(
        &r,
        &[
            "pipeline.yaml:10:",
            "shared param `f` holds `${env.HOME}`",
            "not substituted",
        ],
    );
    assert!(!r.stderr.contains("cannot read file"), "{}", r.stderr);
    let ws = workspace(
        "version: 1\nseed: 1\nremotes:\n  cache: file://${env.HOME}/cache\nstages:\n  a:\n    uses: random_vector\n    params: {n: 3}\n",
    );
    let r = ws.expect(&["push", "--remote", "cache"], 2);
    has(&r, &["remote `cache`", "holds a `${...}` reference"]);
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  a:\n    uses: random_vector\n    params: {n: 3}\n    inputs:\n      offset: ${env.HOME}/x.json\n",
    );
    let r = refused(&ws, &["run"]);
    has(
        &r,
        &["`${env.HOME}`: a pipeline file does not read environment variables"],
    );

    // A directory is not a missing file.
    let ws = workspace("");
    std::fs::create_dir(ws.file("net.bif")).unwrap();
    let r = ws.expect(&["query", "--network", "net.bif", "--target", "A"], 2);
    has(&r, &["net.bif: is a directory"]);
    assert!(!r.stderr.contains("no such file"), "{}", r.stderr);
}

#[test]
fn a_missing_store_object_says_which_stage_to_run() {
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  a:\n    uses: random_vector\n    params: {n: 3}\n",
    );
    ws.ok(&["run", "-q"]);
    ws.ok(&["show", "a"]);
    for o in ws.objects() {
        std::fs::remove_file(o).unwrap();
    }
    let r = ws.expect(&["show", "a"], 1);
    has(
        &r,
        &[
            "`a.vector` is recorded in the lock",
            "not in the store",
            "run `pipeline run a` first",
        ],
    );
}

#[test]
fn a_byte_order_mark_does_not_hide_the_first_column() {
    let rows = [
        "1\tgrasp\tgreen1\tcircle\tsmall\tfast\tslow\tslow\tlong",
        "2\ttap\tyellow\tbox\tbig\tslow\tmedium\tfast\tshort",
        "3\ttouch\tblue\tcircle\tmedium\tmedium\tfast\tslow\tshort",
    ];
    let table = format!(
        "\u{feff}Exp\tAction\tColor\tShape\tSize\tObjVel\tObjHandVel\tHandVel\tContact\n{}\n",
        rows.join("\n")
    );
    let ws = workspace(
        "version: 1\nseed: 1\nstages:\n  trials:\n    uses: import_trials\n    inputs: {trials: data/affdata.tsv}\n",
    );
    ws.write("data/affdata.tsv", &table);
    let r = ws.ok(&["run", "-q"]);
    assert!(!r.stderr.contains("Exp"), "{}", r.stderr);
    let summary = ws.read("results/trials/summary.md");
    assert!(summary.contains("grasp"), "{summary}");
}

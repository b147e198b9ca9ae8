//! End to end: a lab's own stages (issue 23). A `command` stage's metrics reach the lock,
//! `pipeline metrics` and a sweep's `exp show`; directory and glob inputs and directory
//! outputs go through the cache, `results/`, a downstream stage and `verify --rerun`; a
//! plain file name is a file; a Python virtual environment (made by `python3 -m venv`) puts
//! its packages in the key; `pass_env` passes a variable without entering the key; and bad
//! input is refused with nothing written.

use crate::common::{Ws, workspace};
use testsupport::prerequisite::missing;

/// A training step in `sh`: reads every file of `data/`, writes a model directory and a
/// metrics object (nested, so it flattens to dotted names).
const TRAIN_SH: &str = r#"set -e
data=$1; model=$2; scores=$3; lr=$4
mkdir -p "$model/weights"
n=$(cat "$data"/*.csv | wc -l)
echo "lr=$lr rows=$n" > "$model/weights/w.txt"
echo "trained" > "$model/README"
printf '{"acc": %s, "val": {"rows": %s}}\n' "$lr" "$n" > "$scores"
echo "thread count ${OMP_NUM_THREADS:-unset}"
"#;

const LAB: &str = r#"version: 1
seed: 1
params: {lr: 0.5}
stages:
  train:
    uses: command
    run: sh {inputs.script} {inputs.data} {outputs.model} {outputs.scores} {params.lr}
    inputs: {script: train.sh, data: data/}
    outputs: {model: model/, scores: scores.json}
    params: {lr: "${params.lr}", metrics: scores, pass_env: [OMP_NUM_THREADS]}
  evaluate:
    uses: command
    run: sh -c "cat {inputs.model}/weights/w.txt {inputs.rows}* > {outputs.report}"
    inputs: {model: train.model, rows: data/*.csv}
    outputs: {report: report.txt}
experiments:
  lrs:
    grid: {params.lr: [0.25, 0.75]}
    metrics: [train.acc, train.val.rows]
"#;

fn lab() -> Ws {
    let w = workspace(LAB);
    w.write("train.sh", TRAIN_SH);
    w.write("data/a.csv", "1\n2\n");
    w.write("data/b.csv", "3\n");
    w.write("data/notes.txt", "not a csv\n");
    w
}

#[test]
fn command_metrics_reach_the_lock_metrics_and_a_sweep() {
    let w = lab();
    w.ok(&["run"]);
    let m: serde_json::Value = serde_json::from_str(&w.read("results/train/metrics.json")).unwrap();
    assert_eq!(m, serde_json::json!({"acc": 0.5, "val.rows": 3.0}));
    let shown = w.ok(&["metrics"]).stdout;
    assert!(shown.contains("val.rows"), "{shown}");
    // The published metrics are the stage's `metrics` output the lock records.
    let digest = testsupport::blake3_hex(w.read("results/train/metrics.json").as_bytes());
    let lock = w.read("pipeline.lock");
    assert!(lock.contains(&format!("metrics: {digest}")), "{lock}");
    w.ok(&["exp", "run", "lrs"]);
    let show = w.ok(&["--json", "exp", "show", "lrs"]).json();
    let rows = show["experiments"].as_array().unwrap();
    let mut accs: Vec<f64> = rows
        .iter()
        .map(|r| r["metrics"]["train.acc"].as_f64().unwrap())
        .collect();
    accs.sort_by(f64::total_cmp);
    assert_eq!(accs, [0.25, 0.75], "{show}");
    assert!(
        rows.iter().all(|r| r["metrics"]["train.val.rows"] == 3.0),
        "{show}"
    );
}

#[test]
fn directories_and_globs_are_inputs_and_outputs_through_cache_and_rerun() {
    let w = lab();
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 2, "{r}");
    // The model directory is published as a tree, and the next stage read it.
    assert_eq!(
        w.read("results/train/model/weights/w.txt"),
        "lr=0.5 rows=3\n"
    );
    assert_eq!(w.read("results/train/model/README"), "trained\n");
    assert_eq!(
        w.read("results/evaluate/report.txt"),
        "lr=0.5 rows=3\n1\n2\n3\n"
    );
    // Nothing changed: everything is cached.
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 0);
    // A file outside the glob reruns only the stage reading the whole directory; status
    // names the file.
    w.write("data/notes.txt", "edited\n");
    let why = w.ok(&["status", "--why"]).stdout;
    assert!(why.contains("notes.txt"), "{why}");
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(
        r["executed"], 1,
        "train reruns, evaluate's inputs are unchanged: {r}"
    );
    // An added csv reruns both; status names it as added.
    w.write("data/c.csv", "4\n");
    let why = w.ok(&["status", "--why"]).stdout;
    assert!(why.contains("+c.csv"), "{why}");
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 2);
    // A deleted results/ directory is restored from the store without executing.
    std::fs::remove_dir_all(w.file("results/train/model")).unwrap();
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 0);
    assert_eq!(
        w.read("results/train/model/weights/w.txt"),
        "lr=0.5 rows=4\n"
    );
    // Recomputing gives the same trees.
    w.ok(&["verify", "--rerun"]);
}

#[test]
fn plain_file_names_are_files_unless_a_stage_output_is_meant() {
    let w = lab();
    // `train.sh` is a file: no stage `train` has an output `sh`.
    w.ok(&["status"]);
    // A stage `train` with output `sh` makes `train.sh` ambiguous: both readings named.
    let both = LAB.replace(
        "outputs: {model: model/, scores: scores.json}",
        "outputs: {model: model/, scores: scores.json, sh: out.sh}",
    );
    let w2 = workspace(&both.replace(
        "inputs: {model: train.model",
        "inputs: {s: train.sh, model: train.model",
    ));
    w2.write("train.sh", TRAIN_SH);
    w2.write("data/a.csv", "1\n");
    let r = w2.expect(&["status"], 2);
    assert!(
        r.stderr
            .contains("could be stage `train`'s output `sh` or the file ./train.sh"),
        "{}",
        r.stderr
    );
    assert!(
        r.stderr.contains("write `./train.sh` for the file"),
        "{}",
        r.stderr
    );
}

#[test]
fn bad_metrics_symlinked_inputs_and_fake_venvs_are_refused_with_nothing_written() {
    // A metrics file holding a string: the stage fails naming the file and the key.
    let w = workspace(
        r#"version: 1
seed: 1
stages:
  s:
    uses: command
    run: cp {inputs.src} {outputs.m}
    inputs: {src: bad.json}
    outputs: {m: m.json}
    params: {metrics: m}
"#,
    );
    w.write("bad.json", r#"{"loss": 1, "acc": "high"}"#);
    let r = w.expect(&["run"], 1);
    assert!(
        r.stderr.contains("outputs/m.json") && r.stderr.contains("key `acc`"),
        "{}",
        r.stderr
    );
    assert!(!w.file("results/s").exists());
    // A directory input holding a symlink: refused before anything runs, the path named.
    let w = lab();
    std::os::unix::fs::symlink("/etc/hostname", w.file("data/link.csv")).unwrap();
    let r = w.expect(&["run"], 2);
    assert!(
        r.stderr.contains("link.csv") && r.stderr.contains("symlink"),
        "{}",
        r.stderr
    );
    assert!(!w.file("results").exists() && !w.file("pipeline.lock").exists());
    // A venv that is not one.
    let w = lab();
    std::fs::create_dir_all(w.file("notavenv/bin")).unwrap();
    let text = LAB.replace("metrics: scores,", "metrics: scores, venv: notavenv,");
    w.write("pipeline.yaml", &text);
    let r = w.expect(&["run"], 2);
    assert!(
        r.stderr.contains("is not a Python environment"),
        "{}",
        r.stderr
    );
    assert!(!w.file("results").exists() && !w.file("pipeline.lock").exists());
}

#[test]
fn pass_env_reaches_the_command_without_entering_the_key() {
    let w = lab();
    let run = |args: &[&str], threads: Option<&str>| -> serde_json::Value {
        let mut cmd = w.cmd(args);
        match threads {
            Some(t) => cmd.env("OMP_NUM_THREADS", t),
            None => cmd.env_remove("OMP_NUM_THREADS"),
        };
        let o = cmd.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let log = |r: &serde_json::Value| {
        r["instances"][0]["log"]
            .as_str()
            .unwrap_or_default()
            .to_string()
    };
    let first = run(&["--json", "run"], None);
    assert!(log(&first).contains("thread count unset"), "{first}");
    let again = run(&["--json", "run", "--force", "train"], Some("3"));
    assert!(log(&again).contains("thread count 3"), "{again}");
    assert_eq!(
        again["instances"][0]["key"], first["instances"][0]["key"],
        "the value is not in the key"
    );
    let cached = run(&["--json", "run"], Some("8"));
    assert_eq!(cached["executed"], 0, "{cached}");
}

const VENV_LAB: &str = r#"version: 1
seed: 1
stages:
  fit:
    uses: command
    run: python fit.py {outputs.env}
    inputs: {script: fit.py}
    outputs: {env: env.json}
    params: {venv: .venv, metrics: env}
  other:
    uses: command
    run: python3 -c "open('{outputs.o}', 'w').write('x')"
    outputs: {o: o.txt}
"#;

const FIT_PY: &str = r#"import json, os, sys
inside = sys.prefix != sys.base_prefix
json.dump({"in_venv": int(inside), "virtual_env_set": int("VIRTUAL_ENV" in os.environ)},
          open(sys.argv[1], "w"))
"#;

#[test]
#[ignore = "needs python3 -m venv (apt: python3-venv)"]
fn a_venv_runs_the_stage_and_a_package_added_reruns_exactly_its_stages() {
    if !venv_available() {
        return;
    }
    let w = workspace(VENV_LAB);
    w.write("fit.py", FIT_PY);
    let made = std::process::Command::new("python3")
        .args(["-m", "venv", "--without-pip", ".venv"])
        .current_dir(w.path())
        .status()
        .unwrap();
    assert!(made.success());
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 2, "{r}");
    let m: serde_json::Value = serde_json::from_str(&w.read("results/fit/metrics.json")).unwrap();
    assert_eq!(
        m,
        serde_json::json!({"in_venv": 1.0, "virtual_env_set": 1.0})
    );
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 0);
    // Install a distribution the way an installer leaves it (a .dist-info with METADATA):
    // only the stage using the venv reruns.
    let site = std::fs::read_dir(w.file(".venv/lib"))
        .unwrap()
        .flatten()
        .map(|e| e.path().join("site-packages"))
        .find(|p| p.is_dir())
        .unwrap();
    let dist = site.join("labtool-1.0.dist-info");
    std::fs::create_dir_all(&dist).unwrap();
    std::fs::write(
        dist.join("METADATA"),
        "Metadata-Version: 2.1\nName: labtool\nVersion: 1.0\n",
    )
    .unwrap();
    let why = w.ok(&["status", "--why"]).stdout;
    assert!(why.contains("venv"), "{why}");
    let r = w.ok(&["--json", "run"]).json();
    assert_eq!(r["executed"], 1, "{r}");
    let ran: Vec<&str> = r["instances"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|i| i["status"] == "executed")
        .filter_map(|i| i["stage"].as_str())
        .collect();
    assert_eq!(ran, ["fit"], "only the stage naming the venv reruns: {r}");
    // Upgrading it reruns again; the files outside the venv are untouched.
    std::fs::write(
        dist.join("METADATA"),
        "Metadata-Version: 2.1\nName: labtool\nVersion: 1.1\n",
    )
    .unwrap();
    assert_eq!(w.ok(&["--json", "run"]).json()["executed"], 1);
    assert_eq!(w.read("fit.py"), FIT_PY);
}

#[test]
fn another_pipeline_file_publishes_into_its_own_results() {
    let w = lab();
    w.ok(&["run"]);
    let lock = w.read("pipeline.lock");
    let model = w.read("results/train/model/weights/w.txt");
    std::fs::copy(w.file("pipeline.yaml"), w.file("other.yaml")).unwrap();
    let text = LAB.replace("params: {lr: 0.5}", "params: {lr: 0.125}");
    w.write("other.yaml", &text);
    w.ok(&["-f", "other.yaml", "run"]);
    assert_eq!(
        w.read("pipeline.lock"),
        lock,
        "the baseline lock is untouched"
    );
    assert_eq!(w.read("results/train/model/weights/w.txt"), model);
    assert_eq!(
        w.read("other.results/train/model/weights/w.txt"),
        "lr=0.125 rows=3\n"
    );
    assert!(w.file("other.lock").is_file());
    w.ok(&["-f", "other.yaml", "verify"]);
    // A second file with the same stem would share other.lock and other.results/: refused.
    w.write("other.yml", &text);
    let r = w.expect(&["-f", "other.yaml", "run"], 2);
    assert!(
        r.stderr.contains("other.yml") && r.stderr.contains("other.results/"),
        "{}",
        r.stderr
    );
}

/// Whether `python3 -m venv` works here; else [`missing`] (a failure under CI).
fn venv_available() -> bool {
    let ok = std::process::Command::new("python3")
        .args(["-m", "venv", "--help"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok || missing::<()>("python3 -m venv (apt-get install python3-venv)").is_some()
}

#[test]
#[ignore = "needs python3 -m venv (apt: python3-venv)"]
fn the_python_template_runs_end_to_end_with_its_sweep() {
    if !venv_available() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bin = crate::common::pipeline();
    let project = dir.path().join("lab");
    bin.expect(
        dir.path(),
        &["init", "--template", "python", project.to_str().unwrap()],
        0,
    );
    for f in ["pipeline.yaml", "train.py", "data/part-1.csv", ".gitignore"] {
        assert!(project.join(f).is_file(), "{f}");
    }
    assert!(!project.join("datasets").exists(), "not the paper");
    let made = std::process::Command::new("python3")
        .args(["-m", "venv", "--without-pip", ".venv"])
        .current_dir(&project)
        .status()
        .unwrap();
    assert!(made.success());
    let r = bin.expect(&project, &["--json", "run"], 0).json();
    assert_eq!(r["executed"], 2, "{r}");
    assert!(project.join("results/train/model/weights.json").is_file());
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(project.join("results/train/metrics.json")).unwrap(),
    )
    .unwrap();
    assert!(m["accuracy"].as_f64().unwrap() > 0.7, "{m}");
    assert_eq!(m["rows"], 80.0, "the two training files, not the holdout");
    bin.expect(&project, &["exp", "run", "lr_sweep"], 0);
    let show = bin
        .expect(&project, &["--json", "exp", "show", "lr_sweep"], 0)
        .json();
    let rows = show["experiments"].as_array().unwrap();
    assert_eq!(rows.len(), 4, "{show}");
    for row in rows {
        for metric in ["train.accuracy", "train.loss", "evaluate.holdout.accuracy"] {
            assert!(row["metrics"][metric].is_number(), "{metric}: {row}");
        }
    }
    bin.expect(&project, &["verify", "--rerun"], 0);
}

#[test]
#[ignore = "needs a SLURM cluster (bash ci/slurm-up.sh); run with --ignored"]
fn directory_inputs_and_outputs_go_through_slurm_with_the_same_lock() {
    if !crate::slurm::cluster() {
        return;
    }
    let local = lab();
    local.ok(&["run"]);
    let w = lab();
    let r = w.ok(&["--json", "run", "--executor", "slurm"]).json();
    assert_eq!(r["executed"], 2, "{r}");
    assert_eq!(w.read("pipeline.lock"), local.read("pipeline.lock"));
    assert_eq!(
        w.read("results/train/model/weights/w.txt"),
        "lr=0.5 rows=3\n"
    );
    w.ok(&["verify", "--rerun", "--executor", "slurm"]);
}

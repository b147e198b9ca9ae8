//! The engine as a library: run a pipeline in a temp workspace, then read back what the run
//! archive is built from; and the status reasons for a kind whose version was bumped.

use engine::base::events::{CollectSink, EventKind};
use engine::ops::run::{RunOptions, run};
use engine::{InputSpec, OutputSpec, Registry, Stage, StageContext, StageError, Workspace};

const PIPELINE: &str = "version: 1\nseed: 11\nparams:\n  n: 4\nstages:\n  v:\n    uses: random_vector\n    params: {n: \"${params.n}\"}\n  m:\n    uses: random_vector\n    matrix: {k: [1, 2, 3]}\n    params: {n: 2, scale: \"${matrix.k}\"}\n  all:\n    uses: combine\n    params: {op: concat}\n    inputs: {parts: [v.vector, m.vector]}\n";

fn registry() -> Registry {
    let mut r = Registry::new();
    engine::kinds::register(&mut r);
    r
}

#[test]
fn a_run_leaves_everything_an_archive_needs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pipeline.yaml");
    std::fs::write(&file, PIPELINE).unwrap();
    let ws = Workspace::for_pipeline_file(&file);
    let reg = registry();
    let overrides = vec!["params.n=5".to_string()];
    let plan = engine::plan::load(
        &file,
        &reg,
        &overrides,
        engine::plan::PlanOptions::default(),
    )
    .unwrap();
    let mut sink = CollectSink::default();
    let report = run(
        &ws,
        &plan,
        &RunOptions {
            jobs: 2,
            ..Default::default()
        },
        &mut sink,
        &mut |_| {},
    )
    .unwrap();
    assert!(report.ok);
    assert_eq!(report.executed, 5);
    // Events: every instance planned, started and finished; sequence numbers count up.
    let kinds: Vec<EventKind> = sink.0.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds.iter().filter(|k| **k == EventKind::Planned).count(),
        5
    );
    assert_eq!(
        kinds.iter().filter(|k| **k == EventKind::Finished).count(),
        5
    );
    assert!(sink.0.iter().enumerate().all(|(i, e)| e.seq == i as u64));
    assert!(
        sink.0
            .iter()
            .filter(|e| e.kind == EventKind::Finished)
            .all(|e| e.duration_ms.is_some())
    );

    let bundle = engine::record::run_record::run_bundle(&ws).unwrap();
    assert_eq!(bundle.pipeline_yaml, PIPELINE);
    assert_eq!(bundle.overrides, overrides);
    assert_eq!(
        bundle.lock_yaml,
        std::fs::read_to_string(&ws.lock_file).unwrap()
    );
    assert_eq!(bundle.record.events.len(), sink.0.len());
    // Five instances, each with its declared output and the engine's `metrics` output.
    assert_eq!(bundle.artifacts.len(), 10);
    assert_eq!(
        bundle
            .artifacts
            .iter()
            .filter(|a| a.output == "metrics")
            .count(),
        5
    );
    let v = bundle
        .artifacts
        .iter()
        .find(|a| a.instance == "v" && a.output == "vector")
        .unwrap();
    assert_eq!(v.file, "vector.json");
    let bytes = bundle.read_artifact(&v.digest).unwrap();
    assert_eq!(bytes.len() as u64, v.size);
    let values: Vec<f64> = serde_json::from_slice(&bytes).unwrap();
    assert_eq!(values.len(), 5, "the override reached the stage");
    let metric = bundle
        .record
        .instances
        .iter()
        .find(|i| i.instance == "v")
        .unwrap()
        .metrics["sum"];
    assert_eq!(metric, values.iter().sum::<f64>());
    // The concatenation holds v's 5 values and then the 3 matrix items' 2 values each.
    let all = bundle
        .artifacts
        .iter()
        .find(|a| a.instance == "all")
        .unwrap();
    let all: Vec<f64> =
        serde_json::from_slice(&bundle.read_artifact(&all.digest).unwrap()).unwrap();
    assert_eq!(all.len(), 5 + 3 * 2);
    assert_eq!(&all[..5], &values[..]);
}

struct Versioned<const V: u32>;
impl<const V: u32> Stage for Versioned<V> {
    type Params = serde_json::Value;
    const NAME: &'static str = "versioned";
    const VERSION: u32 = V;
    const DOC: &'static str = "test";
    const INPUTS: &'static [InputSpec] = &[];
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished("x", "x.json", "")];
    fn run(&self, _: serde_json::Value, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        ctx.output_json("x", &V)
    }
}

#[test]
fn status_names_a_bumped_kind_version() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pipeline.yaml");
    std::fs::write(
        &file,
        "version: 1\nseed: 1\nstages:\n  s:\n    uses: versioned\n",
    )
    .unwrap();
    let ws = Workspace::for_pipeline_file(&file);
    let mut v1 = Registry::new();
    v1.register_stage(Versioned::<1>);
    let plan = engine::plan::load(&file, &v1, &[], engine::plan::PlanOptions::default()).unwrap();
    run(
        &ws,
        &plan,
        &RunOptions {
            jobs: 1,
            ..Default::default()
        },
        &mut CollectSink::default(),
        &mut |_| {},
    )
    .unwrap();
    let mut v2 = Registry::new();
    v2.register_stage(Versioned::<2>);
    let plan = engine::plan::load(&file, &v2, &[], engine::plan::PlanOptions::default()).unwrap();
    let st = engine::ops::status::status(&ws, &plan, &[], &[]).unwrap();
    assert_eq!(st.stages[0].action, engine::ops::status::Action::Run);
    assert_eq!(
        st.stages[0].reasons[0].text,
        "kind `versioned` version bumped 1 → 2"
    );
}

/// Opens no remote: these runs name none.
fn no_remote(url: &str) -> Result<engine::remote::Remote, String> {
    Err(format!("no remote in this test ({url})"))
}

#[test]
fn the_run_operation_replays_a_no_op_rerun_for_a_library_user_too() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pipeline.yaml");
    std::fs::write(&file, PIPELINE).unwrap();
    let ws = Workspace::for_pipeline_file(&file);
    let reg = registry();
    let request = || engine::ops::run::RunRequest {
        options: RunOptions {
            jobs: 2,
            ..Default::default()
        },
        ..Default::default()
    };
    let go = |req| {
        engine::ops::run::run_pipeline(
            &ws,
            &reg,
            req,
            &no_remote,
            &mut engine::base::events::NullSink,
            &mut |_| {},
        )
        .unwrap()
    };
    let first = go(request());
    assert!(first.plan.is_some() && first.report.executed == 5);
    // A file younger than two seconds is not trusted by its stat identity: no record yet.
    std::thread::sleep(std::time::Duration::from_millis(2100));
    let planned = go(request());
    assert!(planned.plan.is_some(), "a planned no-op writes the record");
    assert_eq!((planned.report.executed, planned.report.cached), (0, 5));
    let replayed = go(request());
    assert!(replayed.plan.is_none(), "replayed without planning");
    assert_eq!((replayed.report.executed, replayed.report.cached), (0, 5));
    // A forced stage, or an override, is never answered from the record.
    let mut forced = request();
    forced.options.force = vec!["v".into()];
    let forced = go(forced);
    assert!(forced.plan.is_some());
    assert_eq!(forced.report.executed, 1);
}

#[test]
fn at_one_job_instances_run_one_after_another_in_instance_order_with_the_lock_of_two() {
    // The same pipeline at -j 1 (run inline, no worker thread) and -j 2 (worker threads).
    let run_at = |jobs: usize| {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("pipeline.yaml");
        std::fs::write(&file, PIPELINE).unwrap();
        let ws = Workspace::for_pipeline_file(&file);
        let reg = registry();
        let plan =
            engine::plan::load(&file, &reg, &[], engine::plan::PlanOptions::default()).unwrap();
        let mut sink = CollectSink::default();
        let options = RunOptions {
            jobs,
            ..Default::default()
        };
        let report = run(&ws, &plan, &options, &mut sink, &mut |_| {}).unwrap();
        assert!(report.ok && report.executed == 5, "-j {jobs}");
        let lock = std::fs::read_to_string(&ws.lock_file).unwrap();
        (sink.0, lock)
    };
    let (one, lock_one) = run_at(1);
    let (_, lock_two) = run_at(2);
    assert_eq!(lock_one, lock_two, "the lock does not depend on -j");
    // At -j 1 every instance starts only after the one before it finished, and in
    // instance order: planned ×5, then started/finished pairs of v, m ×3, all.
    let ran: Vec<(EventKind, String)> = one
        .iter()
        .filter(|e| e.kind != EventKind::Planned)
        .map(|e| (e.kind, e.instance.clone()))
        .collect();
    assert_eq!(ran.len(), 10, "{ran:?}");
    for pair in ran.chunks(2) {
        assert_eq!(pair[0].0, EventKind::Started, "{ran:?}");
        assert_eq!(pair[1].0, EventKind::Finished, "{ran:?}");
        assert_eq!(pair[0].1, pair[1].1, "{ran:?}");
    }
    assert_eq!(ran[0].1, "v");
    assert_eq!(ran[8].1, "all");
}

/// What the sink of `events_reach_the_sink_together_and_before_each_instance_runs` has
/// been given: started and finished events so far.
static SEEN: std::sync::Mutex<(usize, usize)> = std::sync::Mutex::new((0, 0));

/// Checks, as it runs, that its own `started` event already reached the sink.
struct Watched;
impl Stage for Watched {
    type Params = serde_json::Value;
    const NAME: &'static str = "watched";
    const VERSION: u32 = 1;
    const DOC: &'static str = "test";
    const INPUTS: &'static [InputSpec] = &[];
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished("x", "x.json", "")];
    fn run(&self, p: serde_json::Value, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let (started, finished) = *SEEN.lock().unwrap();
        if started != finished + 1 {
            return Err(StageError::new(format!(
                "ran with {started} started and {finished} finished events given to the sink"
            )));
        }
        ctx.output_json("x", &p)
    }
}

/// Records each call it gets as one batch.
#[derive(Default)]
struct Batches(Vec<Vec<(EventKind, String)>>);
impl engine::base::events::EventSink for Batches {
    fn event(&mut self, e: &engine::base::events::RunEvent) {
        self.events(std::slice::from_ref(e));
    }
    fn events(&mut self, es: &[engine::base::events::RunEvent]) {
        let mut seen = SEEN.lock().unwrap();
        for e in es {
            match e.kind {
                EventKind::Started => seen.0 += 1,
                EventKind::Finished => seen.1 += 1,
                _ => {}
            }
        }
        self.0
            .push(es.iter().map(|e| (e.kind, e.instance.clone())).collect());
    }
}

#[test]
fn events_reach_the_sink_together_and_before_each_instance_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pipeline.yaml");
    std::fs::write(
        &file,
        "version: 1\nseed: 1\nstages:\n  w:\n    uses: watched\n    matrix: {k: [1, 2, 3]}\n    params: {k: \"${matrix.k}\"}\n",
    )
    .unwrap();
    let ws = Workspace::for_pipeline_file(&file);
    let mut reg = Registry::new();
    reg.register_stage(Watched);
    let plan = engine::plan::load(&file, &reg, &[], engine::plan::PlanOptions::default()).unwrap();
    let mut sink = Batches::default();
    let report = run(
        &ws,
        &plan,
        &RunOptions {
            jobs: 1,
            ..Default::default()
        },
        &mut sink,
        &mut |_| {},
    )
    .unwrap();
    // Each instance found its own `started` event given to the sink before it ran.
    assert!(report.ok, "{:?}", report.instances);
    assert_eq!(report.executed, 3);
    // The sink got every event once, in order, and an instance's `finished` event together
    // with the next one's `started` (at `-j 1` nothing runs between them): one write of the
    // event log, not two.
    let flat: Vec<(String, String)> = sink
        .0
        .iter()
        .flatten()
        .map(|(k, i)| (k.as_str().to_string(), i.clone()))
        .collect();
    let expected: Vec<(String, String)> = report
        .events
        .iter()
        .map(|e| (e.kind.clone(), e.instance.clone()))
        .collect();
    assert_eq!(flat, expected);
    let after_planned: Vec<Vec<EventKind>> = sink
        .0
        .iter()
        .map(|b| b.iter().map(|(k, _)| *k).collect::<Vec<_>>())
        .filter(|b| !b.contains(&EventKind::Planned))
        .collect();
    use EventKind::{Finished, Started};
    assert_eq!(
        after_planned,
        vec![
            vec![Started],
            vec![Finished, Started],
            vec![Finished, Started],
            vec![Finished]
        ]
    );
}

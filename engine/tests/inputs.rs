//! File inputs of a plan: listed once each in plan order, their lock digests equal the
//! content hash (plain and matrix stages), and a plan re-pointed at copies in another
//! directory reproduces the same lock.

use engine::base::canonical::Digest;
use engine::base::events::NullSink;
use engine::ops::run::{RunOptions, run};
use engine::plan::inputs::{file_inputs, locked_file_digests, remap_file_inputs};
use engine::store::Store;
use engine::store::lock::Lock;
use engine::{Registry, Workspace};
use std::collections::BTreeMap;

const PIPELINE: &str = "version: 1\nseed: 3\nallow_paths: [../outside]\nparams:\n  off: data/offset.json\nstages:\n  a:\n    uses: random_vector\n    params: {n: 2}\n    inputs: {offset: \"${params.off}\"}\n  m:\n    uses: random_vector\n    matrix: {k: [1, 2]}\n    params: {n: 2, scale: \"${matrix.k}\"}\n    inputs: {offset: ../outside/b.json}\n  all:\n    uses: combine\n    params: {op: concat}\n    inputs: {parts: [a.vector, m.vector, data/offset.json]}\n";

fn registry() -> Registry {
    let mut r = Registry::new();
    engine::kinds::register(&mut r);
    r
}

fn run_ws(ws: &Workspace, plan: &engine::plan::Plan) {
    let opts = RunOptions {
        jobs: 1,
        ..Default::default()
    };
    let report = run(ws, plan, &opts, &mut NullSink, &mut |_| {}).unwrap();
    assert!(report.ok, "{:?}", report.failures);
}

#[test]
fn file_inputs_their_lock_digests_and_remapping() {
    let root = tempfile::tempdir().unwrap();
    let wsdir = root.path().join("ws");
    std::fs::create_dir_all(wsdir.join("data")).unwrap();
    std::fs::create_dir_all(root.path().join("outside")).unwrap();
    std::fs::write(wsdir.join("pipeline.yaml"), PIPELINE).unwrap();
    std::fs::write(wsdir.join("data/offset.json"), "[1, 2]").unwrap();
    std::fs::write(root.path().join("outside/b.json"), "[10, 20]").unwrap();
    let reg = registry();
    let file = wsdir.join("pipeline.yaml");
    let ws = Workspace::for_pipeline_file(&file);
    let plan = engine::plan::load(&file, &reg, &[], engine::plan::PlanOptions::default()).unwrap();
    let all: Vec<usize> = (0..plan.stages.len()).collect();

    let inputs = file_inputs(&plan, &all);
    let texts: Vec<&str> = inputs.iter().map(|i| i.text.as_str()).collect();
    assert_eq!(texts, ["data/offset.json", "../outside/b.json"]);
    assert_eq!(inputs[1].path, wsdir.join("../outside/b.json"));

    run_ws(&ws, &plan);
    let lock_text = std::fs::read_to_string(&ws.lock_file).unwrap();
    let lock = Lock::parse(&lock_text, "pipeline.lock").unwrap();
    let store = Store::open(&ws.store_dir);
    let digests = locked_file_digests(&plan, &lock, &store, &all);
    // `all` reads data/offset.json in a list of sources (no single-file digest), but `a`
    // (plain) and `m` (matrix, via its items object) record one each.
    assert_eq!(
        digests,
        BTreeMap::from([
            ("data/offset.json".to_string(), Digest::of(b"[1, 2]")),
            ("../outside/b.json".to_string(), Digest::of(b"[10, 20]")),
        ])
    );

    // Copies elsewhere, under other names: the re-pointed plan reproduces the lock.
    let other = tempfile::tempdir().unwrap();
    std::fs::write(other.path().join("pipeline.yaml"), PIPELINE).unwrap();
    std::fs::write(other.path().join("x.json"), "[1, 2]").unwrap();
    std::fs::write(other.path().join("y.json"), "[10, 20]").unwrap();
    let file2 = other.path().join("pipeline.yaml");
    let ws2 = Workspace::for_pipeline_file(&file2);
    let mut plan2 =
        engine::plan::load(&file2, &reg, &[], engine::plan::PlanOptions::default()).unwrap();
    let map = BTreeMap::from([
        ("data/offset.json".to_string(), other.path().join("x.json")),
        ("../outside/b.json".to_string(), other.path().join("y.json")),
    ]);
    // a, m[k=1], m[k=2], and the file in all's list.
    assert_eq!(remap_file_inputs(&mut plan2, &map), 4);
    run_ws(&ws2, &plan2);
    assert_eq!(std::fs::read_to_string(&ws2.lock_file).unwrap(), lock_text);
}

//! The engine's remote-cache logic against an in-process remote whose behaviour the tests
//! control (answers, failures, latency, damage): push and pull of what a lock refers to,
//! read-through runs, refusal of damaged objects, ordering (an entry never precedes its
//! objects), bounded parallel lookups, and giving up on a dead remote. The real servers are
//! exercised by the root tests (`tests/remote_*.rs`).

use engine::Workspace;
use engine::base::canonical::Digest;
use engine::base::events::NullSink;
use engine::ops::run::{RunOptions, RunReport, run};
use engine::ops::transfer::{NoProgress, pull, push};
use engine::remote::{Remote, RemoteCache, RemoteError, RemoteKey};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

/// A remote in memory. `down` makes every request fail as unreachable; `read_only` refuses
/// PUTs; `latency` delays every request; `fail_put` refuses PUTs of one entry.
#[derive(Default)]
struct MemoryRemote {
    entries: Mutex<BTreeMap<String, Vec<u8>>>,
    down: AtomicBool,
    read_only: AtomicBool,
    latency: Option<Duration>,
    fail_put: Mutex<Option<String>>,
    requests: AtomicUsize,
    in_flight: AtomicUsize,
    peak: AtomicUsize,
    parallel: usize,
}

impl MemoryRemote {
    fn enter(&self) -> Result<(), RemoteError> {
        self.requests.fetch_add(1, Ordering::SeqCst);
        let n = self.in_flight.fetch_add(1, Ordering::SeqCst) + 1;
        self.peak.fetch_max(n, Ordering::SeqCst);
        if let Some(l) = self.latency {
            std::thread::sleep(l);
        }
        self.in_flight.fetch_sub(1, Ordering::SeqCst);
        if self.down.load(Ordering::SeqCst) {
            return Err(RemoteError::Unreachable("connection refused".into()));
        }
        Ok(())
    }
    fn paths(&self, prefix: &str) -> Vec<String> {
        self.entries
            .lock()
            .unwrap()
            .keys()
            .filter(|k| k.starts_with(prefix))
            .cloned()
            .collect()
    }
}

impl RemoteCache for MemoryRemote {
    fn url(&self) -> &str {
        "memory://test"
    }
    fn get(&self, key: &RemoteKey) -> Result<Option<Vec<u8>>, RemoteError> {
        self.enter()?;
        Ok(self.entries.lock().unwrap().get(&key.path()).cloned())
    }
    fn contains(&self, key: &RemoteKey) -> Result<bool, RemoteError> {
        self.enter()?;
        Ok(self.entries.lock().unwrap().contains_key(&key.path()))
    }
    fn put(&self, key: &RemoteKey, bytes: &[u8]) -> Result<(), RemoteError> {
        self.enter()?;
        if self.read_only.load(Ordering::SeqCst) {
            return Err(RemoteError::Forbidden("PUT answered 405".into()));
        }
        if self.fail_put.lock().unwrap().as_deref() == Some(key.path().as_str()) {
            return Err(RemoteError::Other("PUT answered 500".into()));
        }
        self.entries
            .lock()
            .unwrap()
            .insert(key.path(), bytes.to_vec());
        Ok(())
    }
    fn parallelism(&self) -> usize {
        if self.parallel == 0 { 8 } else { self.parallel }
    }
}

fn registry() -> engine::Registry {
    let mut r = engine::Registry::new();
    engine::kinds::register(&mut r);
    r
}

fn sweep(n: usize) -> String {
    format!(
        "version: 1\nseed: 5\nstages:\n  base:\n    uses: random_vector\n    params: {{n: 3}}\n  sweep:\n    uses: random_vector\n    matrix: {{t: {{range: [0, {n}]}}}}\n    params: {{n: 2, scale: \"${{matrix.t}}\"}}\n  total:\n    uses: combine\n    params: {{op: sum}}\n    inputs: {{parts: sweep.vector}}\n"
    )
}

struct Clone {
    _dir: tempfile::TempDir,
    ws: Workspace,
    text: String,
}

fn clone(text: &str) -> Clone {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("pipeline.yaml");
    std::fs::write(&file, text).unwrap();
    Clone {
        ws: Workspace::for_pipeline_file(&file),
        _dir: dir,
        text: text.to_string(),
    }
}

impl Clone {
    fn run(&self, remote: Option<&Arc<MemoryRemote>>, push: bool) -> RunReport {
        let reg = registry();
        let plan = engine::plan::plan_from_text(
            &self.text,
            "pipeline.yaml",
            &self.ws.dir,
            &reg,
            &[],
            engine::plan::PlanOptions::default(),
        )
        .unwrap();
        let opts = RunOptions {
            jobs: 2,
            remote: remote.map(|r| Remote(r.clone() as Arc<dyn RemoteCache>)),
            push,
            ..Default::default()
        };
        run(&self.ws, &plan, &opts, &mut NullSink, &mut |_| {}).unwrap()
    }
    fn locks(&self) -> Vec<(String, engine::store::lock::Lock)> {
        engine::store::locks::read_locks(std::slice::from_ref(&self.ws.lock_file)).unwrap()
    }
    fn lock_text(&self) -> String {
        std::fs::read_to_string(&self.ws.lock_file).unwrap()
    }
    /// Another clone of the same commit: the pipeline file and the lock, no store.
    fn second(&self) -> Clone {
        let c = clone(&self.text);
        std::fs::write(&c.ws.lock_file, self.lock_text()).unwrap();
        c
    }
    fn store(&self) -> engine::store::Store {
        engine::store::Store::open(&self.ws.store_dir)
    }
}

#[test]
fn push_then_pull_moves_exactly_what_the_lock_refers_to() {
    let a = clone(&sweep(30));
    a.run(None, false);
    let remote = Arc::new(MemoryRemote::default());
    let locks = a.locks();
    let r = push(&a.store(), remote.as_ref(), &locks, &NoProgress);
    assert!(r.complete, "{r:?}");
    let refs = engine::store::references::referenced(&locks, &mut |d| {
        a.store().get(d).map_err(|e| e.to_string())
    });
    // Every output of the 32 instances plus the matrix's items object, and every key.
    assert_eq!(refs.runs.len(), 32);
    assert_eq!(remote.paths("cas/").len(), refs.objects.len());
    assert_eq!(remote.paths("ac/").len(), 32);
    assert_eq!(r.objects.transferred, refs.objects.len());
    // Resumable: nothing left to send.
    let again = push(&a.store(), remote.as_ref(), &locks, &NoProgress);
    assert_eq!(
        (again.objects.transferred, again.entries.transferred),
        (0, 0)
    );
    assert_eq!(again.objects.present, refs.objects.len());

    let b = a.second();
    // Pushing from a clone that never ran: nothing to send, said briefly.
    let elsewhere = MemoryRemote::default();
    let empty = push(&b.store(), &elsewhere, &b.locks(), &NoProgress);
    assert!(!empty.complete);
    assert!(
        empty.problems.iter().any(|p| p.contains("items object")),
        "{:?}",
        empty.problems
    );
    // The first few missing objects by name (each stage also has its metrics), not all.
    assert!(empty.problems.len() <= 9, "{:?}", empty.problems);
    let p = pull(&b.ws, remote.as_ref(), &b.locks(), &NoProgress, &mut |_| {}).unwrap();
    assert!(p.complete, "{p:?}");
    assert_eq!(p.objects.transferred, refs.objects.len());
    assert_eq!(p.bytes, r.bytes);
    let requests = remote.requests.load(Ordering::SeqCst);
    let report = b.run(Some(&remote), false);
    assert_eq!((report.executed, report.cached), (0, 32));
    assert_eq!(
        remote.requests.load(Ordering::SeqCst),
        requests,
        "a local hit asks nothing"
    );
    assert_eq!(b.lock_text(), a.lock_text());
}

#[test]
fn read_through_restores_every_instance_and_looks_up_in_bounded_parallel() {
    let a = clone(&sweep(300));
    let writer = Arc::new(MemoryRemote::default());
    let first = a.run(Some(&writer), true);
    assert_eq!(first.executed, 302);
    let pushed = first.remote.unwrap().pushed.unwrap();
    assert!(pushed.complete, "{pushed:?}");

    // Same content, answers that take 2 ms each, at most 16 in flight.
    let slow = Arc::new(MemoryRemote {
        latency: Some(Duration::from_millis(2)),
        parallel: 16,
        ..Default::default()
    });
    *slow.entries.lock().unwrap() = writer.entries.lock().unwrap().clone();
    let b = a.second();
    let t0 = std::time::Instant::now();
    let report = b.run(Some(&slow), false);
    let elapsed = t0.elapsed();
    assert_eq!((report.executed, report.cached), (0, 302));
    let rt = report.remote.unwrap().read;
    assert_eq!((rt.looked_up, rt.hits), (302, 302));
    let peak = slow.peak.load(Ordering::SeqCst);
    assert!(peak > 1 && peak <= 16, "peak concurrency {peak}");
    // ≥ 604 requests of 2 ms each: serially ≥ 1.2 s.
    assert!(elapsed < Duration::from_millis(1200), "{elapsed:?}");
    assert_eq!(b.lock_text(), a.lock_text());
}

#[test]
fn damaged_objects_are_refused_never_stored_and_recomputed() {
    let a = clone(&sweep(10));
    let remote = Arc::new(MemoryRemote::default());
    a.run(Some(&remote), true);
    // Damage every object of one matrix item on the remote.
    let items = a.locks()[0].1.stage("sweep").unwrap().items.unwrap();
    let record: engine::store::lock::ItemsRecord =
        serde_json::from_slice(&a.store().get(&items).unwrap()).unwrap();
    let victim = &record.items[4];
    let d = victim.outputs["vector"];
    remote
        .entries
        .lock()
        .unwrap()
        .insert(format!("cas/{d}"), b"[1.0, 2.0]\n".to_vec());

    let b = a.second();
    let p = pull(&b.ws, remote.as_ref(), &b.locks(), &NoProgress, &mut |_| {}).unwrap();
    assert_eq!(p.objects.refused, 1, "{p:?}");
    assert!(p.refused[0].contains(&victim.label), "{:?}", p.refused);
    assert!(!p.complete);
    assert!(!b.store().contains(&d));
    assert!(!b.store().contains(&Digest::of(b"[1.0, 2.0]\n")));

    let c = a.second();
    let report = c.run(Some(&remote), false);
    assert_eq!(report.executed, 1);
    let rt = report.remote.unwrap().read;
    assert_eq!(rt.refused.len(), 1);
    assert!(rt.refused[0].contains(&victim.label));
    assert_eq!(c.lock_text(), a.lock_text());
}

#[test]
fn an_entry_is_pushed_only_after_every_object_it_names() {
    let a = clone(&sweep(5));
    a.run(None, false);
    let remote = Arc::new(MemoryRemote::default());
    let items = a.locks()[0].1.stage("sweep").unwrap().items.unwrap();
    let record: engine::store::lock::ItemsRecord =
        serde_json::from_slice(&a.store().get(&items).unwrap()).unwrap();
    let victim = &record.items[2];
    *remote.fail_put.lock().unwrap() = Some(format!("cas/{}", victim.outputs["vector"]));
    let r = push(&a.store(), remote.as_ref(), &a.locks(), &NoProgress);
    assert!(!r.complete);
    assert_eq!(r.objects.failed, 1);
    assert!(!remote.paths("ac/").contains(&format!("ac/{}", victim.key)));
    // Every entry the remote holds names only objects it holds.
    let e = remote.entries.lock().unwrap().clone();
    for (path, bytes) in e.iter().filter(|(p, _)| p.starts_with("ac/")) {
        let entry: engine::store::runs::RunEntry = serde_json::from_slice(bytes).unwrap();
        for d in entry.outputs.values() {
            assert!(e.contains_key(&format!("cas/{d}")), "{path} names {d}");
        }
    }
    *remote.fail_put.lock().unwrap() = None;
    assert!(push(&a.store(), remote.as_ref(), &a.locks(), &NoProgress).complete);
}

#[test]
fn a_dead_remote_is_given_up_after_one_round_and_the_run_computes_locally() {
    let remote = Arc::new(MemoryRemote {
        parallel: 4,
        ..Default::default()
    });
    remote.down.store(true, Ordering::SeqCst);
    let a = clone(&sweep(200));
    let report = a.run(Some(&remote), true);
    assert!(report.ok);
    assert_eq!(report.executed, 202);
    let r = report.remote.unwrap();
    assert!(r.read.unavailable.is_some());
    let notes: Vec<&String> = report
        .notes
        .iter()
        .filter(|n| n.contains("is not usable"))
        .collect();
    assert_eq!(notes.len(), 1, "{:?}", report.notes);
    // One lookup found it dead; the write-through tried once per worker at most.
    assert!(
        remote.requests.load(Ordering::SeqCst) <= 1 + 2 * 4,
        "{}",
        remote.requests.load(Ordering::SeqCst)
    );
    let pushed = r.pushed.unwrap();
    assert!(!pushed.complete && pushed.unavailable.is_some());
    // A read-only remote: the write-through says so and the run is fine.
    let ro = Arc::new(MemoryRemote::default());
    ro.read_only.store(true, Ordering::SeqCst);
    let b = clone(&sweep(3));
    let report = b.run(Some(&ro), true);
    assert!(report.ok);
    let pushed = report.remote.unwrap().pushed.unwrap();
    assert!(pushed.forbidden, "{pushed:?}");
}

//! `pipeline show STAGE[.OUTPUT]`: find the artifact the lock records for a stage output
//! (or a matrix item's: `STAGE[k=v,...].OUTPUT`).

use crate::base::canonical::Digest;
use crate::kind::{METRICS_OUTPUT, OutputSpec};
use crate::plan::{Plan, PlanStage};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::{ItemsRecord, LockStage};
use crate::store::workspace::Workspace;
use std::path::PathBuf;

pub struct ShowTarget {
    pub instance: String,
    pub output: String,
    pub file: String,
    pub digest: Digest,
    /// The object in the store.
    pub path: PathBuf,
    /// The published copy, if the output is published.
    pub result_path: Option<PathBuf>,
}

/// Resolves a selector to an artifact recorded in the lock.
pub fn find(ws: &Workspace, plan: &Plan, selector: &str) -> Result<ShowTarget, EngineError> {
    let (stage_part, item, output) = split_selector(selector);
    let si = plan
        .resolve_targets(&[stage_part.to_string()])
        .map_err(EngineError::Usage)?[0];
    let st = &plan.stages[si];
    let output = chosen_output(st, output)?;
    let store = Store::open(&ws.store_dir);
    let lock = crate::store::locks::read_lock(ws, &mut |_| {})
        .ok_or_else(|| {
            EngineError::Failed(format!(
                "no {}; run `pipeline run` first",
                ws.lock_file.display()
            ))
        })?
        .expand(&store)
        .0;
    let entry = lock.stage(&st.name).ok_or_else(|| {
        EngineError::Failed(format!(
            "stage `{}` is not in the lock; run `pipeline run {}` first",
            st.name, st.name
        ))
    })?;
    let (instance, digest) = if entry.is_matrix() {
        matrix_item(plan, st, entry, item, output, &store)?
    } else {
        (st.name.clone(), entry.outputs.get(output.name).copied())
    };
    let digest = digest.ok_or_else(|| {
        EngineError::Failed(format!("output `{}` not recorded in the lock", output.name))
    })?;
    Ok(ShowTarget {
        result_path: (output.publish && !st.is_matrix())
            .then(|| ws.result_path(&st.name, output.file))
            .flatten(),
        path: store.object_path(&digest),
        instance,
        output: output.name.to_string(),
        file: output.file.to_string(),
        digest,
    })
}

/// The output a selector names; without one, the stage's only output (the engine's
/// `metrics` output does not count: `show STAGE` of a one-output kind prints that output).
fn chosen_output(st: &PlanStage, output: Option<&str>) -> Result<&'static OutputSpec, EngineError> {
    let outputs = st.kind.outputs();
    if let Some(o) = output {
        return outputs.iter().find(|x| x.name == o).ok_or_else(|| {
            let valid: Vec<_> = outputs.iter().map(|x| format!("`{}`", x.name)).collect();
            EngineError::Usage(format!(
                "stage `{}` has no output `{o}` (its outputs: {})",
                st.name,
                valid.join(", ")
            ))
        });
    }
    let mut own = outputs.iter().filter(|o| o.name != METRICS_OUTPUT.name);
    match (own.next(), own.next()) {
        (Some(only), None) => Ok(only),
        _ => {
            let valid: Vec<_> = outputs
                .iter()
                .map(|x| format!("{}.{}", st.name, x.name))
                .collect();
            Err(EngineError::Usage(format!(
                "stage `{}` has several outputs; pick one: {}",
                st.name,
                valid.join(", ")
            )))
        }
    }
}

/// The label and recorded output digest of the matrix item `item` (`[k=v,...]`) of `st`,
/// from the stage's items object.
fn matrix_item(
    plan: &Plan,
    st: &PlanStage,
    entry: &LockStage,
    item: Option<&str>,
    output: &OutputSpec,
    store: &Store,
) -> Result<(String, Option<Digest>), EngineError> {
    let Some(item) = item else {
        let examples: Vec<_> = plan.instances[st.instances.clone()]
            .iter()
            .take(3)
            .map(|i| format!("'{}.{}'", i.label, output.name))
            .collect();
        return Err(EngineError::Usage(format!(
            "`{}` is a matrix stage with {} instances; name one, e.g. {}",
            st.name,
            st.instances.len(),
            examples.join(", ")
        )));
    };
    let label = format!("{}{item}", st.name);
    let items_digest = entry
        .items
        .ok_or_else(|| EngineError::Failed("lock entry has no items".into()))?;
    let items: ItemsRecord = serde_json::from_slice(&store.get(&items_digest)?).map_err(|e| {
        EngineError::Failed(format!("items object of `{}` unreadable: {e}", st.name))
    })?;
    let rec = items
        .items
        .iter()
        .find(|r| r.label == label)
        .ok_or_else(|| {
            let examples: Vec<_> = items
                .items
                .iter()
                .take(3)
                .map(|r| format!("'{}'", r.label))
                .collect();
            EngineError::Usage(format!(
                "no instance `{label}` in the lock (instances look like {})",
                examples.join(", ")
            ))
        })?;
    let digest = rec.outputs.get(output.name).copied();
    Ok((label, digest))
}

/// Reads the artifact (re-hashing it).
/// A missing object (removed by `gc`, a store copied without it, never pulled) says how to get
/// it back.
pub fn read(ws: &Workspace, t: &ShowTarget) -> Result<Vec<u8>, EngineError> {
    match Store::open(&ws.store_dir).get(&t.digest) {
        Err(crate::store::StoreError::Missing { digest, .. }) => {
            let stage = t.instance.split('[').next().unwrap_or(&t.instance);
            Err(EngineError::Failed(format!(
                "`{}.{}` is recorded in the lock (object {}) but is not in the store {}; run `pipeline run {stage}` first (or `pipeline pull` it from a remote cache)",
                t.instance,
                t.output,
                &digest.hex()[..12],
                ws.store_dir.display()
            )))
        }
        r => Ok(r?),
    }
}

/// "fig9[a=1,b=2].out" → ("fig9", Some("[a=1,b=2]"), Some("out")); "learn.model" → ("learn", None, Some("model")).
fn split_selector(s: &str) -> (&str, Option<&str>, Option<&str>) {
    if let Some(open) = s.find('[')
        && let Some(close) = s.rfind(']')
        && close > open
    {
        let rest = &s[close + 1..];
        return (&s[..open], Some(&s[open..=close]), rest.strip_prefix('.'));
    }
    // Output names have no `.`, a sweep member's stage name may (`sw/eta=0.5/table1`).
    match s.rsplit_once('.') {
        Some((a, b)) => (a, None, Some(b)),
        None => (s, None, None),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn selectors() {
        assert_eq!(super::split_selector("learn"), ("learn", None, None));
        assert_eq!(
            super::split_selector("learn.model"),
            ("learn", None, Some("model"))
        );
        assert_eq!(
            super::split_selector("f[a=0.1,t=2].r"),
            ("f", Some("[a=0.1,t=2]"), Some("r"))
        );
        assert_eq!(
            super::split_selector("f[a=0.1]"),
            ("f", Some("[a=0.1]"), None)
        );
        assert_eq!(
            super::split_selector("sw/eta=0.5/table1.summary"),
            ("sw/eta=0.5/table1", None, Some("summary"))
        );
    }
}

//! What a running stage sees: its label, seed, input bytes, and where its outputs go.
//!
//! The context checks the kind's declarations as the stage uses them: reading an undeclared
//! input or writing an undeclared output is an error that names the valid ones, and after
//! `run` returns the engine checks that every declared output was written.

use crate::base::canonical::Digest;
use crate::base::canonical::canonical_json;
use crate::base::scratch::{ScratchLease, ScratchPool};
use crate::kind::memo::DecodeCache;
use crate::kind::{METRICS_OUTPUT, OutputSpec, ParamError, StageKind};
use rand::SeedableRng;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

/// A stage failure, with a message for people.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageError {
    message: String,
}

impl StageError {
    pub fn new(message: impl Into<String>) -> Self {
        StageError {
            message: message.into(),
        }
    }
    /// Prefixes the message with what was being done ("reading trials: ...").
    pub fn context(self, what: impl fmt::Display) -> Self {
        StageError {
            message: format!("{what}: {}", self.message),
        }
    }
    pub fn message(&self) -> &str {
        &self.message
    }
    /// Wraps any displayable error (for library errors without a `From` impl here).
    pub fn from_display(e: impl fmt::Display) -> Self {
        StageError::new(e.to_string())
    }
}

impl fmt::Display for StageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for StageError {}

macro_rules! stage_error_from {
    ($($t:ty),*) => {$(
        impl From<$t> for StageError {
            fn from(e: $t) -> Self { StageError::new(e.to_string()) }
        }
    )*};
}
stage_error_from!(
    std::io::Error,
    serde_json::Error,
    ParamError,
    std::fmt::Error,
    std::num::ParseFloatError,
    std::num::ParseIntError,
    std::str::Utf8Error,
    std::string::FromUtf8Error,
    String,
    &str
);

/// The bytes of one connected input: a list of one, or all instances of a matrix stage.
#[derive(Debug, Clone)]
pub struct InputData {
    /// "discretize.trials" or the file path as written in the pipeline file.
    pub source: String,
    /// The items' bytes: one, or all instances of a matrix stage (then the kind declared the
    /// input `many`).
    pub items: Vec<Arc<[u8]>>,
    /// A file name for each item (the upstream output's declared file, or the input file's
    /// base name), for kinds that hand inputs to programs as files; may be empty.
    pub names: Vec<String>,
    /// `Digest::of` each item's bytes, when the one who built this knows them (the engine
    /// does: every item it loads is checked against its digest); may be empty, then
    /// [`StageContext::decoded`] hashes the items itself.
    pub digests: Vec<Digest>,
}

/// The context handed to [`StageKind::run`].
pub struct StageContext<'a> {
    kind: &'a dyn StageKind,
    label: &'a str,
    seed: u64,
    params: &'a serde_json::Value,
    inputs: &'a BTreeMap<String, InputData>,
    outputs: BTreeMap<String, Vec<u8>>,
    metrics: BTreeMap<String, f64>,
    log: Option<String>,
    decode_cache: Option<&'a DecodeCache>,
    scratch_pool: Option<&'a ScratchPool>,
}

impl<'a> StageContext<'a> {
    /// Builds a context; the engine does this, and so can tests of a kind (see
    /// [`crate::kind::testing::run_kind`] for the one-call form).
    pub fn new(
        kind: &'a dyn StageKind,
        label: &'a str,
        seed: u64,
        params: &'a serde_json::Value,
        inputs: &'a BTreeMap<String, InputData>,
    ) -> Self {
        StageContext {
            kind,
            label,
            seed,
            params,
            inputs,
            outputs: BTreeMap::new(),
            metrics: BTreeMap::new(),
            log: None,
            decode_cache: None,
            scratch_pool: None,
        }
    }

    /// Lets [`Self::decoded`] share decoded inputs through `cache` (the executors pass one
    /// cache per run; without one, every call decodes).
    pub fn with_decode_cache(mut self, cache: &'a DecodeCache) -> Self {
        self.decode_cache = Some(cache);
        self
    }

    /// Lets [`Self::scratch_dir`] reuse the run's scratch directories (the executors pass
    /// one pool per worker; without one, every call makes a new directory).
    pub fn with_scratch_pool(mut self, pool: &'a ScratchPool) -> Self {
        self.scratch_pool = Some(pool);
        self
    }

    /// A scratch directory for this stage alone, holding nothing but the empty directories
    /// `dirs`: one of the run's, emptied, or a new one (see [`crate::base::scratch`]).
    pub fn scratch_dir(
        &self,
        prefix: &str,
        dirs: &[std::path::PathBuf],
    ) -> std::io::Result<ScratchLease<'a>> {
        self.scratch_dir_holding(prefix, dirs, &[])
    }

    /// [`Self::scratch_dir`], keeping the read-only `files` the stage wants where the
    /// stage before left them intact ([`ScratchLease::holds`] says which; see
    /// [`ScratchPool::take_holding`]).
    pub fn scratch_dir_holding(
        &self,
        prefix: &str,
        dirs: &[std::path::PathBuf],
        files: &[crate::base::scratch::Wanted<'_>],
    ) -> std::io::Result<ScratchLease<'a>> {
        match self.scratch_pool {
            Some(pool) => pool.take_holding(prefix, dirs, files),
            None => crate::base::scratch::take_unpooled(prefix, dirs),
        }
    }

    /// `decode(self)`, memoised per run: an instance whose inputs `inputs` hold the same
    /// bytes as an earlier one's gets the value that one decoded (see [`crate::kind::memo`]). `D`
    /// names the decoding (a marker type of the kind's own); the value must depend on
    /// nothing but those inputs' bytes (not on params, the seed or the label), so the
    /// result is the same with and without a cache. Errors are not kept.
    pub fn decoded<D: 'static, T: Send + Sync + 'static>(
        &self,
        inputs: &[&str],
        decode: impl FnOnce(&Self) -> Result<T, StageError>,
    ) -> Result<Arc<T>, StageError> {
        let Some(cache) = self.decode_cache else {
            return decode(self).map(Arc::new);
        };
        let mut digests = Vec::with_capacity(inputs.len());
        for name in inputs {
            let items = self.inputs(name)?;
            // The items' digests as the engine verified them, rather than hashing the bytes
            // again for every instance (the same digests either way).
            let known = self
                .inputs
                .get(*name)
                .map(|data| &data.digests[..])
                .filter(|known| known.len() == items.len());
            // One digest per input over its item count and items, so that items cannot
            // move between inputs unnoticed.
            let mut h = blake3::Hasher::new();
            h.update(&(items.len() as u64).to_le_bytes());
            for (k, item) in items.iter().enumerate() {
                let digest = known.map_or_else(|| Digest::of(item), |known| known[k]);
                h.update(&digest.0);
            }
            digests.push(Digest(*h.finalize().as_bytes()));
        }
        cache.get_or_decode::<D, T, StageError>(digests, || decode(self))
    }

    /// A value that is a pure function of `key`, computed once per run and shared by every
    /// instance that asks for the same `D` and `key` (see [`crate::kind::memo`]); without a cache,
    /// computed every time. `key` must encode everything the value depends on (the content of
    /// what it reads, the params and seed it uses), so the result is the same with and without
    /// the cache. For work that instances with different params have in common, e.g. a
    /// sampler's chain that two settings post-process differently. `D` names the computation
    /// (a marker type of the kind's own). Errors are not kept.
    pub fn memo<D: 'static, T: Send + Sync + 'static>(
        &self,
        key: &[u8],
        compute: impl FnOnce() -> Result<T, StageError>,
    ) -> Result<Arc<T>, StageError> {
        match self.decode_cache {
            Some(cache) => cache.get_or_decode::<D, T, StageError>(vec![Digest::of(key)], compute),
            None => compute().map(Arc::new),
        }
    }

    /// [`Self::memo`] of several values, `compute(i)` being the value of `keys[i]`, in the
    /// order of `keys`. The values no other instance is computing at that moment are computed
    /// (or found) first, then the rest are waited for: two instances that need the same
    /// values at the same time split the work instead of one waiting for the other. On an
    /// error the values are computed in order, so the error is the first key's whatever the
    /// threads did.
    pub fn memo_all<D: 'static, T: Send + Sync + 'static>(
        &self,
        keys: &[Vec<u8>],
        compute: impl Fn(usize) -> Result<T, StageError>,
    ) -> Result<Vec<Arc<T>>, StageError> {
        let Some(cache) = self.decode_cache else {
            return (0..keys.len()).map(|i| compute(i).map(Arc::new)).collect();
        };
        let digest = |i: usize| vec![Digest::of(&keys[i])];
        let mut values: Vec<Option<Arc<T>>> = vec![None; keys.len()];
        let mut failed = false;
        for (i, value) in values.iter_mut().enumerate() {
            match cache.try_get_or_decode::<D, T, StageError>(digest(i), || compute(i)) {
                Some(Ok(v)) => *value = Some(v),
                Some(Err(_)) => {
                    failed = true;
                    break;
                }
                None => {}
            }
        }
        let mut out = Vec::with_capacity(keys.len());
        for (i, value) in values.into_iter().enumerate() {
            out.push(match value {
                Some(v) if !failed => v,
                _ => cache.get_or_decode::<D, T, StageError>(digest(i), || compute(i))?,
            });
        }
        Ok(out)
    }

    /// Instance label, e.g. "fig9_trial[error_rate=0.1,trial=7]".
    pub fn stage_name(&self) -> &str {
        self.label
    }
    /// Derived seed of this instance.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// A fresh `ChaCha8Rng::seed_from_u64(seed)`; every call starts the same stream.
    pub fn rng(&self) -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(self.seed)
    }
    /// The fully resolved params (what [`StageKind::check_params`] accepted).
    pub fn params(&self) -> &serde_json::Value {
        self.params
    }

    fn declared_input(&self, name: &str) -> Result<(), StageError> {
        if self.kind.inputs().iter().any(|i| i.name == name) {
            Ok(())
        } else {
            let valid: Vec<_> = self
                .kind
                .inputs()
                .iter()
                .map(|i| format!("`{}`", i.name))
                .collect();
            Err(StageError::new(format!(
                "kind `{}` has no input `{name}` (declared: {})",
                self.kind.name(),
                if valid.is_empty() {
                    "none".to_string()
                } else {
                    valid.join(", ")
                }
            )))
        }
    }

    fn connected(&self, name: &str) -> Result<&InputData, StageError> {
        self.declared_input(name)?;
        self.inputs.get(name).ok_or_else(|| {
            StageError::new(format!(
                "input `{name}` is not connected in the pipeline file"
            ))
        })
    }

    /// A single input's bytes. For a `many` input holding several items, use [`Self::inputs`].
    pub fn input(&self, name: &str) -> Result<&[u8], StageError> {
        let data = self.connected(name)?;
        match data.items.as_slice() {
            [one] => Ok(one),
            items => Err(StageError::new(format!(
                "input `{name}` ({}) holds {} items; read it with inputs()",
                data.source,
                items.len()
            ))),
        }
    }
    /// All items of a `many` input, in matrix order (a list of one for a plain source; an
    /// empty list for an optional input left unconnected).
    pub fn inputs(&self, name: &str) -> Result<Vec<&[u8]>, StageError> {
        self.declared_input(name)?;
        let optional = self
            .kind
            .inputs()
            .iter()
            .any(|i| i.name == name && i.optional);
        if optional && !self.inputs.contains_key(name) {
            return Ok(Vec::new());
        }
        Ok(self.connected(name)?.items.iter().map(|b| &b[..]).collect())
    }
    /// A single input parsed as JSON.
    pub fn input_json<T: DeserializeOwned>(&self, name: &str) -> Result<T, StageError> {
        let bytes = self.input(name)?;
        parse_json(bytes)
            .map_err(|e| e.context(format!("input `{name}` ({})", self.source_of(name))))
    }
    /// Every item of a `many` input parsed as JSON.
    pub fn inputs_json<T: DeserializeOwned>(&self, name: &str) -> Result<Vec<T>, StageError> {
        let source = self.source_of(name).to_string();
        self.inputs(name)?
            .into_iter()
            .enumerate()
            .map(|(i, b)| {
                parse_json(b).map_err(|e| e.context(format!("input `{name}` ({source}) item {i}")))
            })
            .collect()
    }
    /// The file names of an input's items (see [`InputData::names`]); empty if unknown.
    pub fn input_names(&self, name: &str) -> Vec<String> {
        self.inputs
            .get(name)
            .map(|d| d.names.clone())
            .unwrap_or_default()
    }
    /// Whether an (optional) input is connected.
    pub fn has_input(&self, name: &str) -> bool {
        self.inputs.contains_key(name)
    }
    /// "discretize.trials" or the file path, for messages.
    pub fn input_source(&self, name: &str) -> Option<&str> {
        self.inputs.get(name).map(|d| d.source.as_str())
    }
    fn source_of(&self, name: &str) -> &str {
        self.input_source(name).unwrap_or("unconnected")
    }
    /// `input `NAME` (SOURCE)`, the way messages about an input name it.
    pub fn describe_input(&self, name: &str) -> String {
        format!("input `{name}` ({})", self.source_of(name))
    }
    /// A stage error about one input: `input `NAME` (SOURCE): WHAT`.
    pub fn input_error(&self, name: &str, what: impl fmt::Display) -> StageError {
        StageError::new(format!("{}: {what}", self.describe_input(name)))
    }
    /// A single input as UTF-8 text.
    pub fn input_text(&self, name: &str) -> Result<&str, StageError> {
        let bytes = self.input(name)?;
        std::str::from_utf8(bytes)
            .map_err(|e| self.input_error(name, format!("not UTF-8 text: {e}")))
    }

    fn declared_output(&self, name: &str) -> Result<&'static OutputSpec, StageError> {
        self.kind
            .outputs()
            .iter()
            .find(|o| o.name == name)
            .ok_or_else(|| {
                let valid: Vec<_> = self
                    .kind
                    .outputs()
                    .iter()
                    .map(|o| format!("`{}`", o.name))
                    .collect();
                StageError::new(format!(
                    "kind `{}` has no output `{name}` (declared: {})",
                    self.kind.name(),
                    if valid.is_empty() {
                        "none".to_string()
                    } else {
                        valid.join(", ")
                    }
                ))
            })
    }

    /// Writes a declared output. Writing the same output twice is an error, and so is
    /// writing `metrics` (the engine writes it from [`Self::metric`]).
    pub fn output(&mut self, name: &str, bytes: Vec<u8>) -> Result<(), StageError> {
        if name == METRICS_OUTPUT.name {
            return Err(StageError::new(
                "output `metrics` is written by the engine; record metrics with ctx.metric()",
            ));
        }
        self.declared_output(name)?;
        if self.outputs.contains_key(name) {
            return Err(StageError::new(format!("output `{name}` written twice")));
        }
        self.outputs.insert(name.to_string(), bytes);
        Ok(())
    }
    /// Writes a declared output as canonical JSON.
    pub fn output_json<T: Serialize>(&mut self, name: &str, value: &T) -> Result<(), StageError> {
        let bytes =
            canonical_json(value).map_err(|e| StageError::new(format!("output `{name}`: {e}")))?;
        self.output(name, bytes)
    }
    /// Keeps a log of the execution (a program's stdout and stderr) in the run record. It is
    /// never an artifact: it may hold timings and other things that differ between runs.
    pub fn log(&mut self, text: String) {
        self.log = Some(text);
    }
    /// Records a metric (in the run record, `--json` and archives). Last write wins.
    pub fn metric(&mut self, name: &str, value: f64) {
        self.metrics.insert(name.to_string(), value);
    }

    /// Checks that every declared output was written and hands outputs and metrics over. If
    /// the kind declares the engine's `metrics` output (every registered kind does), it is
    /// written here from the recorded metrics.
    pub fn finish(mut self) -> Result<StageOutputs, StageError> {
        if self
            .kind
            .outputs()
            .iter()
            .any(|o| o.name == METRICS_OUTPUT.name)
        {
            let bytes = canonical_json(&self.metrics)
                .map_err(|e| StageError::new(format!("metrics: {e}")))?;
            self.outputs.insert(METRICS_OUTPUT.name.to_string(), bytes);
        }
        let missing: Vec<_> = self
            .kind
            .outputs()
            .iter()
            .filter(|o| !self.outputs.contains_key(o.name))
            .map(|o| format!("`{}`", o.name))
            .collect();
        if !missing.is_empty() {
            return Err(StageError::new(format!(
                "kind `{}` did not write declared output{} {}",
                self.kind.name(),
                if missing.len() > 1 { "s" } else { "" },
                missing.join(", ")
            )));
        }
        Ok(StageOutputs {
            outputs: self.outputs,
            metrics: self.metrics,
            log: self.log,
        })
    }
}

fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, StageError> {
    serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_slice(bytes)).map_err(
        |e| {
            let path = e.path().to_string();
            if path.is_empty() || path == "." {
                StageError::new(e.inner().to_string())
            } else {
                StageError::new(format!("at `{path}`: {}", e.inner()))
            }
        },
    )
}

/// What a stage produced: every declared output's bytes and its metrics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageOutputs {
    pub outputs: BTreeMap<String, Vec<u8>>,
    pub metrics: BTreeMap<String, f64>,
    /// The execution's log (see [`StageContext::log`]).
    pub log: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::mpsc::channel;
    use std::time::Duration;

    struct Squares;

    /// A kind with nothing declared: the memo tests need a context, not a kind.
    struct Nothing;
    impl crate::kind::Stage for Nothing {
        type Params = serde_json::Value;
        const NAME: &'static str = "nothing";
        const VERSION: u32 = 1;
        const DOC: &'static str = "";
        const INPUTS: &'static [crate::kind::InputSpec] = &[];
        const OUTPUTS: &'static [OutputSpec] = &[];
        fn run(&self, _: serde_json::Value, _: &mut StageContext<'_>) -> Result<(), StageError> {
            Ok(())
        }
    }

    /// A kind with one `many` input `x`, for the decoded-input tests.
    struct OneInput;
    impl crate::kind::Stage for OneInput {
        type Params = serde_json::Value;
        const NAME: &'static str = "one_input";
        const VERSION: u32 = 1;
        const DOC: &'static str = "";
        const INPUTS: &'static [crate::kind::InputSpec] = &[crate::kind::InputSpec::many("x", "")];
        const OUTPUTS: &'static [OutputSpec] = &[];
        fn run(&self, _: serde_json::Value, _: &mut StageContext<'_>) -> Result<(), StageError> {
            Ok(())
        }
    }

    /// `decoded` keys a decoding by the same digests whether the items' digests come with
    /// the input (as the engine hands them over) or are hashed from the bytes: a context of
    /// either kind finds what the other decoded, and other bytes are decoded afresh.
    #[test]
    fn decoded_keys_by_the_items_digests_known_or_hashed() {
        struct Lengths;
        let cache = DecodeCache::new();
        let calls = AtomicUsize::new(0);
        let decode_with = |items: &[&[u8]], known: bool| {
            let data = InputData {
                source: "test.x".into(),
                items: items.iter().map(|b| Arc::from(*b)).collect(),
                names: Vec::new(),
                digests: if known {
                    items.iter().map(|b| Digest::of(b)).collect()
                } else {
                    Vec::new()
                },
            };
            let (kind, params) = (OneInput, serde_json::json!({}));
            let inputs = BTreeMap::from([("x".to_string(), data)]);
            let ctx =
                StageContext::new(&kind, "test", 0, &params, &inputs).with_decode_cache(&cache);
            let v = ctx.decoded::<Lengths, _>(&["x"], |ctx| {
                calls.fetch_add(1, Ordering::SeqCst);
                Ok(ctx.inputs("x")?.iter().map(|b| b.len()).sum::<usize>())
            });
            *v.unwrap()
        };
        assert_eq!(decode_with(&[b"ab", b"cde"], false), 5);
        assert_eq!(decode_with(&[b"ab", b"cde"], true), 5);
        assert_eq!(calls.load(Ordering::SeqCst), 1);
        assert_eq!(decode_with(&[b"ab", b"cdef"], true), 6);
        assert_eq!(decode_with(&[b"ab", b"cdef"], false), 6);
        assert_eq!(decode_with(&[b"abcde"], true), 5);
        assert_eq!(calls.load(Ordering::SeqCst), 3);
    }

    fn keys(n: usize) -> Vec<Vec<u8>> {
        (0..n).map(|i| format!("square {i}").into_bytes()).collect()
    }

    fn with_context<R>(cache: Option<&DecodeCache>, f: impl FnOnce(&StageContext<'_>) -> R) -> R {
        let kind = Nothing;
        let (params, inputs) = (serde_json::json!({}), BTreeMap::new());
        let mut ctx = StageContext::new(&kind, "test", 0, &params, &inputs);
        if let Some(cache) = cache {
            ctx = ctx.with_decode_cache(cache);
        }
        f(&ctx)
    }

    fn values(v: Vec<Arc<usize>>) -> Vec<usize> {
        v.into_iter().map(|v| *v).collect()
    }

    #[test]
    fn memo_all_computes_each_key_once_per_cache() {
        let cache = DecodeCache::new();
        let calls = AtomicUsize::new(0);
        let square = |i: usize| {
            calls.fetch_add(1, Ordering::SeqCst);
            Ok(i * i)
        };
        for _ in 0..3 {
            let v = with_context(Some(&cache), |ctx| {
                ctx.memo_all::<Squares, _>(&keys(5), square)
            });
            assert_eq!(values(v.unwrap()), [0, 1, 4, 9, 16]);
        }
        assert_eq!(calls.load(Ordering::SeqCst), 5);
        // Without a cache every call computes.
        let v = with_context(None, |ctx| ctx.memo_all::<Squares, _>(&keys(5), square));
        assert_eq!(values(v.unwrap()), [0, 1, 4, 9, 16]);
        assert_eq!(calls.load(Ordering::SeqCst), 10);
    }

    /// Two instances needing the same values at once: the second skips the value the first
    /// is computing and computes the next one itself (it does not wait), and each value is
    /// computed once.
    #[test]
    fn memo_all_splits_the_work_between_threads() {
        let cache = DecodeCache::new();
        let calls = AtomicUsize::new(0);
        let (first_inside_tx, first_inside_rx) = channel();
        let (second_done_tx, second_done_rx) = channel();
        let k = keys(4);
        let (cache, calls, k) = (&cache, &calls, &k);
        std::thread::scope(|s| {
            let first = s.spawn(move || {
                with_context(Some(cache), |ctx| {
                    ctx.memo_all::<Squares, _>(k, |i| {
                        calls.fetch_add(1, Ordering::SeqCst);
                        if i == 0 {
                            first_inside_tx.send(()).unwrap();
                            // Holds value 0 until the second thread has computed one.
                            second_done_rx
                                .recv_timeout(Duration::from_secs(30))
                                .unwrap();
                        }
                        Ok(i * i)
                    })
                })
            });
            first_inside_rx
                .recv_timeout(Duration::from_secs(30))
                .unwrap();
            let second = with_context(Some(cache), |ctx| {
                ctx.memo_all::<Squares, _>(k, |i| {
                    calls.fetch_add(1, Ordering::SeqCst);
                    assert_ne!(i, 0, "value 0 is the first thread's");
                    let _ = second_done_tx.send(i);
                    Ok(i * i)
                })
            });
            assert_eq!(values(second.unwrap()), [0, 1, 4, 9]);
            assert_eq!(values(first.join().unwrap().unwrap()), [0, 1, 4, 9]);
        });
        assert_eq!(calls.load(Ordering::SeqCst), 4);
    }

    #[test]
    fn memo_all_reports_the_first_failing_key() {
        let cache = DecodeCache::new();
        let r = with_context(Some(&cache), |ctx| {
            ctx.memo_all::<Squares, usize>(&keys(5), |i| {
                if i == 1 || i == 3 {
                    Err(StageError::new(format!("key {i} fails")))
                } else {
                    Ok(i)
                }
            })
        });
        assert_eq!(r.unwrap_err().message(), "key 1 fails");
        // Errors are not kept: the same keys succeed once they can.
        let v = with_context(Some(&cache), |ctx| ctx.memo_all::<Squares, _>(&keys(5), Ok));
        assert_eq!(values(v.unwrap()), [0, 1, 2, 3, 4]);
    }
}

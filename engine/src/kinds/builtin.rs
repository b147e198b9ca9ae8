//! The engine's own small stage kinds, for tests, demos and benchmarks: `random_vector`,
//! `combine`, `sleep`, `fail`, and the deliberately nondeterministic `test_nondeterministic`
//! (for testing `verify --rerun`; see [`super::register`]).

use crate::kind::context::{StageContext, StageError};
use crate::kind::{InputSpec, OutputSpec, Stage};
use rand::RngExt;
use serde::Deserialize;

/// Writes `n` seeded uniform values in `[-scale, scale)`, plus an optional input vector.
pub struct RandomVector;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomVectorParams {
    pub n: usize,
    #[serde(default = "one")]
    pub scale: f64,
}
fn one() -> f64 {
    1.0
}

impl Stage for RandomVector {
    type Params = RandomVectorParams;
    const NAME: &'static str = "random_vector";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "n seeded uniform values in [-scale, scale), plus `offset` elementwise if connected";
    const INPUTS: &'static [InputSpec] = &[InputSpec::optional(
        "offset",
        "JSON vector of length n added elementwise",
    )];
    const CODE: &'static [(&'static str, &'static str)] = crate::kinds::code::BUILTIN;
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "vector",
        "vector.json",
        "JSON array of n numbers",
    )];

    fn validate(&self, p: &RandomVectorParams) -> Vec<crate::kind::ParamError> {
        let mut e = Vec::new();
        crate::kind::check_size(&mut e, "n", p.n as u64, 100_000_000, |n| {
            format!(
                "{} of numbers as JSON text",
                crate::base::limits::bytes(n * 20.0)
            )
        });
        e
    }

    fn run(&self, p: RandomVectorParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let mut rng = ctx.rng();
        let mut v: Vec<f64> = (0..p.n)
            .map(|_| p.scale * (2.0 * rng.random::<f64>() - 1.0))
            .collect();
        if ctx.has_input("offset") {
            let offset: Vec<f64> = ctx.input_json("offset")?;
            if offset.len() != v.len() {
                return Err(StageError::new(format!(
                    "input `offset` has {} values, expected n = {}",
                    offset.len(),
                    v.len()
                )));
            }
            v.iter_mut().zip(&offset).for_each(|(a, b)| *a += b);
        }
        ctx.metric("sum", v.iter().sum());
        ctx.output_json("vector", &v)
    }
}

/// Combines a list of JSON vectors, in order: elementwise sum, concatenation, or length.
pub struct Combine;

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
pub enum CombineOp {
    Sum,
    Concat,
    Length,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CombineParams {
    pub op: CombineOp,
}

impl Stage for Combine {
    type Params = CombineParams;
    const NAME: &'static str = "combine";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "combines JSON vectors in order: op = sum (elementwise) | concat | length";
    const INPUTS: &'static [InputSpec] = &[InputSpec::many(
        "parts",
        "JSON vectors (all instances of a matrix stage, in matrix order)",
    )];
    const CODE: &'static [(&'static str, &'static str)] = crate::kinds::code::BUILTIN;
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::published(
        "combined",
        "combined.json",
        "JSON array",
    )];

    fn run(&self, p: CombineParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let parts: Vec<Vec<f64>> = ctx.inputs_json("parts")?;
        let out: Vec<f64> = match p.op {
            CombineOp::Concat => parts.concat(),
            CombineOp::Length => vec![parts.iter().map(Vec::len).sum::<usize>() as f64],
            CombineOp::Sum => {
                let n = parts.first().map_or(0, Vec::len);
                let mut acc = vec![0.0; n];
                for (i, part) in parts.iter().enumerate() {
                    if part.len() != n {
                        return Err(StageError::new(format!(
                            "op sum: item {i} has {} values, item 0 has {n}",
                            part.len()
                        )));
                    }
                    // Fixed order: item 0, 1, 2, ... whatever the scheduling was.
                    acc.iter_mut().zip(part).for_each(|(a, b)| *a += b);
                }
                acc
            }
        };
        ctx.metric("items", parts.len() as f64);
        ctx.output_json("combined", &out)
    }
}

/// Sleeps `ms` milliseconds, then writes `{"slept_ms": ms}` (for kill and concurrency tests).
pub struct Sleep;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SleepParams {
    pub ms: u64,
    /// Distinguishes otherwise identical sleeps (part of the output).
    #[serde(default)]
    pub tag: serde_json::Value,
}

impl Stage for Sleep {
    type Params = SleepParams;
    const NAME: &'static str = "sleep";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "sleeps ms milliseconds, then writes {\"slept_ms\": ms, \"tag\": tag}";
    const INPUTS: &'static [InputSpec] = &[InputSpec::optional_many(
        "after",
        "anything; only orders the stages",
    )];
    const CODE: &'static [(&'static str, &'static str)] = crate::kinds::code::BUILTIN;
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "done",
        "done.json",
        "{\"slept_ms\": ms, \"tag\": tag}",
    )];

    fn run(&self, p: SleepParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        std::thread::sleep(std::time::Duration::from_millis(p.ms));
        ctx.output_json("done", &serde_json::json!({"slept_ms": p.ms, "tag": p.tag}))
    }
}

/// Always fails with `message`.
pub struct Fail;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailParams {
    pub message: String,
}

impl Stage for Fail {
    type Params = FailParams;
    const NAME: &'static str = "fail";
    const VERSION: u32 = 1;
    const DOC: &'static str = "always fails with `message` (for tests)";
    const INPUTS: &'static [InputSpec] = &[InputSpec::optional_many(
        "after",
        "anything; only orders the stages",
    )];
    const CODE: &'static [(&'static str, &'static str)] = crate::kinds::code::BUILTIN;
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::published(
        "never",
        "never.json",
        "never written",
    )];

    fn run(&self, p: FailParams, _ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        Err(StageError::new(p.message))
    }
}

/// Writes a value that differs on every execution (wall clock + a process counter); exists
/// only so tests can check that `verify --rerun` catches nondeterminism.
pub struct Nondeterministic;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NondeterministicParams {}

impl Stage for Nondeterministic {
    type Params = NondeterministicParams;
    const NAME: &'static str = "test_nondeterministic";
    const VERSION: u32 = 1;
    const DOC: &'static str = "TEST ONLY: writes a different value on every execution";
    const INPUTS: &'static [InputSpec] = &[InputSpec::optional_many(
        "after",
        "anything; only orders the stages",
    )];
    const CODE: &'static [(&'static str, &'static str)] = crate::kinds::code::BUILTIN;
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "noise",
        "noise.json",
        "a different number every run",
    )];

    fn run(
        &self,
        _p: NondeterministicParams,
        ctx: &mut StageContext<'_>,
    ) -> Result<(), StageError> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        ctx.output_json(
            "noise",
            &serde_json::json!({"nanos": nanos, "pid": std::process::id(), "n": n}),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kind::testing::run_kind;
    use serde_json::json;

    #[test]
    fn random_vector_is_seeded_and_in_range() {
        let p = json!({"n": 50, "scale": 2.0});
        let a = run_kind(&RandomVector, 9, &p, &[]).unwrap();
        let b = run_kind(&RandomVector, 9, &p, &[]).unwrap();
        let c = run_kind(&RandomVector, 10, &p, &[]).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.outputs["vector"], c.outputs["vector"]);
        let v: Vec<f64> = serde_json::from_slice(&a.outputs["vector"]).unwrap();
        assert_eq!(v.len(), 50);
        assert!(v.iter().all(|x| (-2.0..2.0).contains(x)));
    }

    #[test]
    fn combine_sums_in_order_and_checks_lengths() {
        let parts = vec![b"[1,2]".to_vec(), b"[10,20]".to_vec()];
        let out = run_kind(
            &Combine,
            0,
            &json!({"op": "sum"}),
            &[("parts", parts.clone())],
        )
        .unwrap();
        assert_eq!(out.outputs["combined"], b"[11.0,22.0]\n");
        let out = run_kind(&Combine, 0, &json!({"op": "concat"}), &[("parts", parts)]).unwrap();
        assert_eq!(out.outputs["combined"], b"[1.0,2.0,10.0,20.0]\n");
        let bad = vec![b"[1,2]".to_vec(), b"[1]".to_vec()];
        let err = run_kind(&Combine, 0, &json!({"op": "sum"}), &[("parts", bad)]).unwrap_err();
        assert!(err.message().contains("item 1 has 1 values"), "{err}");
    }

    #[test]
    fn bad_params_name_the_param_and_type() {
        let err = run_kind(&RandomVector, 0, &json!({"n": "three"}), &[]).unwrap_err();
        assert!(err.message().contains("param `n`"), "{err}");
        assert!(err.message().contains("expected usize"), "{err}");
        let err = run_kind(&RandomVector, 0, &json!({"n": 3, "sclae": 1}), &[]).unwrap_err();
        assert!(err.message().contains("unknown field `sclae`"), "{err}");
    }

    #[test]
    fn a_stage_that_skips_an_output_is_an_error_naming_it() {
        struct Lazy;
        impl Stage for Lazy {
            type Params = serde_json::Value;
            const NAME: &'static str = "lazy";
            const VERSION: u32 = 1;
            const DOC: &'static str = "";
            const INPUTS: &'static [InputSpec] = &[];
            const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished("a", "a.txt", "")];
            fn run(
                &self,
                _: serde_json::Value,
                ctx: &mut StageContext<'_>,
            ) -> Result<(), StageError> {
                ctx.output("b", vec![]).unwrap_err();
                Ok(())
            }
        }
        let err = run_kind(&Lazy, 0, &json!({}), &[]).unwrap_err();
        assert!(
            err.message().contains("did not write declared output `a`"),
            "{err}"
        );
    }

    #[test]
    fn an_unconnected_optional_many_input_reads_as_an_empty_list() {
        struct Count;
        impl Stage for Count {
            type Params = serde_json::Value;
            const NAME: &'static str = "count";
            const VERSION: u32 = 1;
            const DOC: &'static str = "";
            const INPUTS: &'static [InputSpec] = &[InputSpec::optional_many("xs", "")];
            const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished("n", "n.json", "")];
            fn run(
                &self,
                _: serde_json::Value,
                ctx: &mut StageContext<'_>,
            ) -> Result<(), StageError> {
                let n = ctx.inputs("xs")?.len();
                assert!(ctx.inputs("nope").is_err());
                ctx.output_json("n", &n)
            }
        }
        let out = run_kind(&Count, 0, &json!({}), &[]).unwrap();
        assert_eq!(out.outputs["n"], b"0\n");
        let out = run_kind(&Count, 0, &json!({}), &[("xs", vec![vec![1], vec![2]])]).unwrap();
        assert_eq!(out.outputs["n"], b"2\n");
    }
}

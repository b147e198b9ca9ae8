//! Sweeps: named grids of overrides declared under `experiments:` in the pipeline file.
//!
//! ```yaml
//! experiments:
//!   eta_sensitivity:
//!     grid: {params.eta: [1, 3, 5], seed: {range: [1, 12]}}
//!     metrics: [table1.exp2_seeds_passing]
//! ```
//!
//! Every combination of the grid values (first key slowest, as in a stage matrix) is a
//! *member*: the pipeline run with those overrides, named after them (`eta=1,seed=1`). A
//! sweep is run in one plan: each member's stages are resolved with its overrides and merged
//! into the plan, and a member stage that computes exactly what another stage of the plan
//! computes (same stage, params, seeds and inputs) is that stage, so members share their
//! common upstream work and a member equal to the baseline costs nothing.
//!
//! A stage of the pipeline itself can read a sweep: the input source
//! `experiments.NAME.STAGE.OUTPUT` gives, to a `many` input, that output of every member in
//! grid order, and `${experiments.NAME.points}` (also `names`, `grid`, `keys`, `metrics`)
//! gives the member points to its params. The member stages such a source needs are part of
//! the baseline's plan and lock (grouped under `experiments.NAME`).

use super::matrix::{expand_matrix, matrix_values};
use super::order::topo_order;
use super::{PlanOptions, Source, StageBuild};
use crate::base::canonical::Digest;
use crate::base::limits::{LIFT_HINT, MAX_SWEEP_MEMBERS, grouped};
use crate::base::names::{is_identifier, nearest};
use crate::base::pos::Pos;
use crate::file::{Entry, PipelineError, RawExperiment, RawPipeline};
use crate::kind::registry::Registry;
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};

/// `${experiments.NAME.FIELD}` values by sweep name and field.
pub type SweepValues = BTreeMap<String, BTreeMap<String, Value>>;

/// A declared sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    pub name: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub doc: Option<String>,
    /// Grid keys and their values, in declaration order.
    pub grid: Vec<(String, Vec<Value>)>,
    /// Overrides every member shares (`KEY=VALUE`).
    pub set: Vec<String>,
    /// Metrics to tabulate (`STAGE.METRIC`).
    pub metrics: Vec<String>,
    /// Stages each member runs, as declared (empty: see [`Sweep::targets`]).
    pub stages: Vec<String>,
    /// Members in grid order.
    pub members: Vec<Member>,
    #[serde(skip)]
    pub pos: Pos,
}

/// One member of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Member {
    /// Named after its grid point: `eta=1,refine_map=true,seed=1`.
    pub name: String,
    /// Grid key → value.
    pub point: Vec<(String, Value)>,
    /// The sweep's `set` overrides, then the point's, as `KEY=VALUE` strings.
    pub overrides: Vec<String>,
    /// When the plan runs this member: its stages (name in the file → plan index).
    #[serde(skip)]
    pub stages: BTreeMap<String, usize>,
}

impl Sweep {
    /// The experiment name of a member: `SWEEP/MEMBER`.
    pub fn experiment_name(&self, m: &Member) -> String {
        format!("{}/{}", self.name, m.name)
    }

    /// The stages each member runs: `stages:` if given, else the stages named by `metrics:`,
    /// else every stage of the pipeline.
    pub fn targets<'a>(&self, all: impl Iterator<Item = &'a str>) -> Vec<String> {
        if !self.stages.is_empty() {
            return self.stages.clone();
        }
        if !self.metrics.is_empty() {
            let mut out: Vec<String> = Vec::new();
            for m in &self.metrics {
                let stage = m.split_once('.').map(|(s, _)| s).unwrap_or(m);
                if !out.iter().any(|s| s == stage) {
                    out.push(stage.to_string());
                }
            }
            return out;
        }
        all.map(str::to_string).collect()
    }

    /// The grid keys, in order.
    pub fn keys(&self) -> Vec<String> {
        self.grid.iter().map(|(k, _)| k.clone()).collect()
    }
}

/// The sweeps of a parsed pipeline file, checked: names, override keys, metric and stage
/// names, distinct member names, and (unless `options` allow large work) the number of
/// members.
pub fn declared(
    raw: &RawPipeline,
    file: &str,
    options: PlanOptions,
) -> Result<Vec<Sweep>, PipelineError> {
    let stage_names: Vec<&str> = raw.stages.keys().collect();
    let mut out = Vec::new();
    for e in &raw.experiments.0 {
        let d = Declaring {
            raw,
            file,
            name: &e.key,
            stage_names: &stage_names,
        };
        out.push(d.sweep(e, options)?);
    }
    Ok(out)
}

/// One sweep being checked: what its checks read.
struct Declaring<'a> {
    raw: &'a RawPipeline,
    file: &'a str,
    /// The sweep's name.
    name: &'a str,
    stage_names: &'a [&'a str],
}

impl Declaring<'_> {
    fn err(&self, pos: Pos, message: String) -> PipelineError {
        PipelineError::new(self.file, Some(pos), message)
    }

    fn sweep(
        &self,
        e: &Entry<RawExperiment>,
        options: PlanOptions,
    ) -> Result<Sweep, PipelineError> {
        let name = self.name;
        if !is_identifier(name) || name == "baseline" {
            return Err(self.err(
                e.key_pos,
                format!(
                    "experiment name `{name}` must match [a-z][a-z0-9_]* and not be `baseline`"
                ),
            ));
        }
        let x = &e.value;
        if x.grid.0.is_empty() {
            return Err(self.err(
                e.pos,
                format!("experiment `{name}`: `grid:` needs at least one key"),
            ));
        }
        let grid = self.grid(x)?;
        let set = self.set(x)?;
        let metrics = self.metrics(x)?;
        let mut stages = Vec::new();
        for s in &x.stages {
            check_stage(self.stage_names, &s.value)
                .map_err(|m| self.err(Pos::of(s), format!("experiment `{name}` stages: {m}")))?;
            stages.push(s.value.clone());
        }
        let n = grid
            .iter()
            .fold(1u64, |n, (_, v)| n.saturating_mul(v.len() as u64));
        if n > MAX_SWEEP_MEMBERS && !options.allow_large {
            return Err(self.err(
                e.key_pos,
                format!(
                    "experiment `{name}` grid: {} members are over the limit of {} per sweep (each is a whole pipeline run); {LIFT_HINT}",
                    grouped(n),
                    grouped(MAX_SWEEP_MEMBERS),
                ),
            ));
        }
        let members = self.members(e.key_pos, &grid, &set)?;
        Ok(Sweep {
            name: name.to_string(),
            doc: x.doc.clone(),
            grid,
            set,
            metrics,
            stages,
            members,
            pos: e.key_pos,
        })
    }

    /// `grid:`: override keys with literal lists of values (or ranges).
    fn grid(&self, x: &RawExperiment) -> Result<Vec<(String, Vec<Value>)>, PipelineError> {
        let name = self.name;
        let mut grid = Vec::new();
        for g in &x.grid.0 {
            check_key(self.raw, &g.key)
                .map_err(|m| self.err(g.key_pos, format!("experiment `{name}` grid: {m}")))?;
            if g.value.to_string().contains("${") {
                return Err(self.err(
                    g.pos,
                    format!(
                        "experiment `{name}` grid `{}`: values are literal (no ${{...}} references)",
                        g.key
                    ),
                ));
            }
            let values = matrix_values(&g.value).map_err(|m| {
                self.err(g.pos, format!("experiment `{name}` grid `{}`: {m}", g.key))
            })?;
            grid.push((g.key.clone(), values));
        }
        Ok(grid)
    }

    /// `set:`: overrides every member shares (none of them also in the grid).
    fn set(&self, x: &RawExperiment) -> Result<Vec<String>, PipelineError> {
        let name = self.name;
        let mut set = Vec::new();
        for s in &x.set.0 {
            check_key(self.raw, &s.key)
                .map_err(|m| self.err(s.key_pos, format!("experiment `{name}` set: {m}")))?;
            if x.grid.get(&s.key).is_some() {
                return Err(self.err(
                    s.key_pos,
                    format!(
                        "experiment `{name}`: `{}` is both in `set:` and in `grid:`",
                        s.key
                    ),
                ));
            }
            set.push(override_text(&s.key, &s.value));
        }
        Ok(set)
    }

    /// `metrics:`: `STAGE.METRIC` of stages the file declares.
    fn metrics(&self, x: &RawExperiment) -> Result<Vec<String>, PipelineError> {
        let name = self.name;
        let mut metrics = Vec::new();
        for m in &x.metrics {
            let pos = Pos::of(m);
            let Some((stage, metric)) = m.value.split_once('.') else {
                return Err(self.err(
                    pos,
                    format!(
                        "experiment `{name}` metric `{}`: write STAGE.METRIC, e.g. table1.exp2_seeds_passing",
                        m.value
                    ),
                ));
            };
            check_stage(self.stage_names, stage).map_err(|e| {
                self.err(
                    pos,
                    format!("experiment `{name}` metric `{}`: {e}", m.value),
                )
            })?;
            if metric.is_empty() {
                return Err(self.err(
                    pos,
                    format!("experiment `{name}` metric `{}`: no metric name", m.value),
                ));
            }
            metrics.push(m.value.clone());
        }
        Ok(metrics)
    }

    /// One member per grid point (first key slowest), each with a distinct name.
    fn members(
        &self,
        pos: Pos,
        grid: &[(String, Vec<Value>)],
        set: &[String],
    ) -> Result<Vec<Member>, PipelineError> {
        let mut members: Vec<Member> = Vec::new();
        for point in expand_matrix(grid) {
            let mname = point_name(&point);
            if let Some(other) = members.iter().find(|m| m.name == mname) {
                return Err(self.err(
                    pos,
                    format!(
                        "experiment `{}`: two grid points are both named `{mname}` ({} and {}); make the values distinct as text",
                        self.name,
                        show_point(&other.point),
                        show_point(&point)
                    ),
                ));
            }
            let mut overrides = set.to_vec();
            overrides.extend(point.iter().map(|(k, v)| override_text(k, v)));
            members.push(Member {
                name: mname,
                point,
                overrides,
                stages: BTreeMap::new(),
            });
        }
        Ok(members)
    }
}

fn check_stage(names: &[&str], stage: &str) -> Result<(), String> {
    if names.contains(&stage) {
        return Ok(());
    }
    let hint = nearest(stage, names.iter().copied())
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    Err(format!("no stage `{stage}`{hint}"))
}

/// Checks an override key against the file as written: `seed`, `params.NAME[.KEY...]`,
/// `STAGE.matrix.AXIS` or `STAGE.PARAM[.KEY...]` (whether the kind has that param is decided
/// when the plan is built).
pub fn check_key(raw: &RawPipeline, key: &str) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    match parts.as_slice() {
        ["seed"] => Ok(()),
        ["params", name, ..] => {
            if raw.params.get(name).is_some() {
                Ok(())
            } else {
                let valid: Vec<_> = raw.params.keys().map(|k| format!("`{k}`")).collect();
                Err(format!(
                    "`{key}`: no shared param `{name}` (shared params: {})",
                    if valid.is_empty() {
                        "none".into()
                    } else {
                        valid.join(", ")
                    }
                ))
            }
        }
        [stage, "matrix", axis] => {
            let names: Vec<&str> = raw.stages.keys().collect();
            check_stage(&names, stage).map_err(|e| format!("`{key}`: {e}"))?;
            let st = &raw.stages.get(stage).expect("checked").value;
            if st.matrix.get(axis).is_some() {
                Ok(())
            } else {
                let axes: Vec<_> = st.matrix.keys().map(|k| format!("`{k}`")).collect();
                Err(format!(
                    "`{key}`: stage `{stage}` has no matrix axis `{axis}` ({})",
                    if axes.is_empty() {
                        "it has no matrix".to_string()
                    } else {
                        format!("axes: {}", axes.join(", "))
                    }
                ))
            }
        }
        [stage, _param, ..] => {
            let names: Vec<&str> = raw.stages.keys().collect();
            check_stage(&names, stage).map_err(|e| format!("`{key}`: {e}"))
        }
        _ => Err(format!(
            "`{key}`: a key is params.NAME, STAGE.PARAM, STAGE.matrix.AXIS or seed"
        )),
    }
}

/// The value the file writes for override key `key` (before any override): a shared param,
/// a stage's param (also inside a mapping), a matrix axis, or the seed. None if the file
/// does not write it.
pub fn written_value(raw: &RawPipeline, key: &str) -> Option<Value> {
    let parts: Vec<&str> = key.split('.').collect();
    let dig = |mut v: &Value, rest: &[&str]| -> Option<Value> {
        for k in rest {
            v = v.get(k)?;
        }
        Some(v.clone())
    };
    match parts.as_slice() {
        ["seed"] => Some(raw.seed.value.clone()),
        ["params", name, rest @ ..] => dig(&raw.params.get(name)?.value, rest),
        [stage, "matrix", axis] => {
            Some(raw.stages.get(stage)?.value.matrix.get(axis)?.value.clone())
        }
        [stage, param, rest @ ..] => {
            dig(&raw.stages.get(stage)?.value.params.get(param)?.value, rest)
        }
        _ => None,
    }
}

/// `KEY=VALUE` with the value as compact JSON (which `--set` reads back as YAML).
pub fn override_text(key: &str, value: &Value) -> String {
    format!(
        "{key}={}",
        serde_json::to_string(value).unwrap_or_else(|_| "null".into())
    )
}

fn show_point(point: &[(String, Value)]) -> String {
    let parts: Vec<String> = point.iter().map(|(k, v)| format!("{k}={v}")).collect();
    format!("{{{}}}", parts.join(", "))
}

/// A grid point's member name: `eta=1,refine_map=true,seed=1`.
pub fn point_name(point: &[(String, Value)]) -> String {
    let parts: Vec<String> = point
        .iter()
        .map(|(k, v)| {
            let text = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            format!("{}={}", short_key(k), sanitize(&text))
        })
        .collect();
    shorten(&parts.join(","))
}

/// The name an experiment gets from its `--set` overrides: `eta=5`, `table1.seeds=100,seed=3`.
pub fn overrides_name(overrides: &[String]) -> String {
    let parts: Vec<String> = overrides
        .iter()
        .map(|o| match o.split_once('=') {
            Some((k, v)) => format!("{}={}", short_key(k.trim()), sanitize(v.trim())),
            None => sanitize(o),
        })
        .collect();
    shorten(&parts.join(","))
}

fn short_key(k: &str) -> &str {
    k.strip_prefix("params.").unwrap_or(k)
}

/// Keeps `[A-Za-z0-9._+-]`; any run of other characters becomes one `_`.
fn sanitize(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() || matches!(c, '.' | '+' | '-') {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    let t = out.trim_matches('_');
    if t.is_empty() { "_".into() } else { t.into() }
}

/// Names longer than 80 characters keep their first 60 and a digest of the whole.
fn shorten(s: &str) -> String {
    if s.len() <= 80 {
        return s.to_string();
    }
    let mut cut = 60;
    while !s.is_char_boundary(cut) {
        cut -= 1;
    }
    format!("{}~{}", &s[..cut], &Digest::of(s.as_bytes()).hex()[..8])
}

/// The values `${experiments.NAME.FIELD}` resolves to.
pub fn reference_values(sweeps: &[Sweep]) -> SweepValues {
    let mut out = SweepValues::new();
    for s in sweeps {
        let mut f = BTreeMap::new();
        f.insert(
            "points".to_string(),
            Value::Array(
                s.members
                    .iter()
                    .map(|m| {
                        Value::Object(
                            m.point
                                .iter()
                                .map(|(k, v)| (k.clone(), v.clone()))
                                .collect(),
                        )
                    })
                    .collect(),
            ),
        );
        f.insert(
            "names".to_string(),
            Value::Array(
                s.members
                    .iter()
                    .map(|m| Value::String(m.name.clone()))
                    .collect(),
            ),
        );
        f.insert(
            "grid".to_string(),
            Value::Object(
                s.grid
                    .iter()
                    .map(|(k, v)| (k.clone(), Value::Array(v.clone())))
                    .collect(),
            ),
        );
        f.insert(
            "keys".to_string(),
            Value::Array(
                s.grid
                    .iter()
                    .map(|(k, _)| Value::String(k.clone()))
                    .collect(),
            ),
        );
        f.insert(
            "metrics".to_string(),
            Value::Array(s.metrics.iter().cloned().map(Value::String).collect()),
        );
        out.insert(s.name.clone(), f);
    }
    out
}

/// Resolves `NAME.FIELD` of a `${experiments.NAME.FIELD}` reference.
pub fn lookup(values: &SweepValues, rest: &str) -> Result<Value, String> {
    let (name, field) = rest.split_once('.').ok_or(
        "write ${experiments.SWEEP.FIELD}, FIELD one of points, names, grid, keys, metrics",
    )?;
    let fields = values.get(name).ok_or_else(|| {
        let hint = nearest(name, values.keys().map(String::as_str))
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        format!("no sweep `{name}` under `experiments:`{hint}")
    })?;
    fields.get(field).cloned().ok_or_else(|| {
        format!(
            "sweep `{name}` has no field `{field}` (fields: points, names, grid, keys, metrics)"
        )
    })
}

/// Checks a sweep source `SWEEP.STAGE.OUTPUT` (after `experiments.`): the sweep, the stage
/// and the output exist.
pub(crate) fn parse_source(
    rest: &str,
    raw: &RawPipeline,
    registry: &Registry,
    values: &SweepValues,
) -> Result<(String, String, String), String> {
    let mut parts = rest.splitn(3, '.');
    let (Some(sweep), Some(stage), Some(output)) = (parts.next(), parts.next(), parts.next())
    else {
        return Err(format!(
            "`experiments.{rest}`: a sweep source is experiments.SWEEP.STAGE.OUTPUT"
        ));
    };
    if !values.contains_key(sweep) {
        let hint = nearest(sweep, values.keys().map(String::as_str))
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        return Err(format!("no sweep `{sweep}` under `experiments:`{hint}"));
    }
    let names: Vec<&str> = raw.stages.keys().collect();
    check_stage(&names, stage)?;
    let uses = &raw.stages.get(stage).expect("checked").value.uses.value;
    if let Some(kind) = registry.get(uses)
        && !kind.outputs().iter().any(|o| o.name == output)
    {
        let valid: Vec<_> = kind
            .outputs()
            .iter()
            .map(|o| format!("`{}`", o.name))
            .collect();
        return Err(format!(
            "stage `{stage}` (kind `{uses}`) has no output `{output}` (its outputs: {})",
            valid.join(", ")
        ));
    }
    Ok((sweep.to_string(), stage.to_string(), output.to_string()))
}

/// Stage signatures: what decides a stage's results, so that a member stage equal to one
/// already in the plan is that stage.
#[derive(Default)]
pub(crate) struct Signatures(HashMap<Digest, usize>);

impl Signatures {
    /// Everything that decides a stage's results: its name in the file, kind, version,
    /// matrix, and every instance's label, params, seed and input sources (stage sources by
    /// their position in the plan being built). Instance labels are taken without a member
    /// prefix (they decide the derived seeds, which are included anyway).
    fn signature(b: &StageBuild, local_name: &str, prefix: &str) -> Digest {
        #[derive(Serialize)]
        struct Sig<'a> {
            name: &'a str,
            kind: &'a str,
            version: u32,
            matrix: &'a Option<Vec<(String, Vec<Value>)>>,
            instances: Vec<InstSig<'a>>,
        }
        #[derive(Serialize)]
        struct InstSig<'a> {
            label: &'a str,
            params: &'a Value,
            seed: u64,
            inputs: Vec<(&'a str, Vec<SrcSig<'a>>)>,
        }
        #[derive(Serialize)]
        enum SrcSig<'a> {
            File(&'a std::path::Path),
            Stage(usize, &'a str),
        }
        let sig = Sig {
            name: local_name,
            kind: b.kind.name(),
            version: b.kind.version(),
            matrix: &b.matrix,
            instances: b
                .instances
                .iter()
                .map(|i| InstSig {
                    label: i.label.strip_prefix(prefix).unwrap_or(&i.label),
                    params: &i.params,
                    seed: i.seed,
                    inputs: i
                        .inputs
                        .iter()
                        .map(|p| {
                            (
                                p.name.as_str(),
                                p.sources
                                    .iter()
                                    .map(|s| match s {
                                        Source::File { path, .. } => SrcSig::File(path),
                                        Source::Stage { stage, output } => {
                                            SrcSig::Stage(*stage, output)
                                        }
                                    })
                                    .collect(),
                            )
                        })
                        .collect(),
                })
                .collect(),
        };
        // Serialized whole, then hashed in one update (the hasher's cost is per call, and
        // the serializer writes a few bytes at a time). A serialization error (a path that
        // is not UTF-8) leaves the bytes written so far, hashed as before: it would only
        // weaken sharing.
        let mut bytes = Vec::with_capacity(256 * sig.instances.len().max(1));
        let _ = serde_json::to_writer(&mut bytes, &sig);
        Digest::of(&bytes)
    }

    /// Remembers stage `i` of `builds` (a stage of the pipeline itself).
    pub fn insert_existing(&mut self, builds: &[StageBuild], i: usize) {
        let b = &builds[i];
        let sig = Self::signature(b, &b.name[b.prefix.len()..], &b.prefix);
        self.0.entry(sig).or_insert(i);
    }

    /// Merges a member's stages into `builds`: in dependency order, each stage either is one
    /// already there (same signature) or is appended, renamed `PREFIX NAME`, in `group`.
    /// Returns the member's stage names → their positions in `builds`.
    pub fn merge<'r>(
        &mut self,
        builds: &mut Vec<StageBuild<'r>>,
        member: Vec<StageBuild<'r>>,
        prefix: &str,
        group: &str,
    ) -> BTreeMap<String, usize> {
        let names: Vec<&str> = member.iter().map(|b| b.name.as_str()).collect();
        let deps: Vec<Vec<usize>> = member.iter().map(|b| b.deps.clone()).collect();
        // The member's stages are a subset of a pipeline whose order is already checked.
        let order = topo_order(&deps, &names).unwrap_or_else(|_| (0..member.len()).collect());
        let mut map = vec![usize::MAX; member.len()];
        let mut member: Vec<Option<StageBuild<'r>>> = member.into_iter().map(Some).collect();
        let mut out = BTreeMap::new();
        for mi in order {
            let Some(mut b) = member[mi].take() else {
                continue;
            };
            b.deps = b.deps.iter().map(|&d| map[d]).collect();
            for inst in &mut b.instances {
                for p in &mut inst.inputs {
                    for s in &mut p.sources {
                        if let Source::Stage { stage, .. } = s {
                            *stage = map[*stage];
                        }
                    }
                }
            }
            let local = b.name.clone();
            let sig = Self::signature(&b, &local, "");
            let at = match self.0.get(&sig) {
                Some(&existing) => existing,
                None => {
                    let at = builds.len();
                    b.name = format!("{prefix}{local}");
                    for inst in &mut b.instances {
                        inst.label = format!("{prefix}{}", inst.label);
                        inst.stage = at;
                    }
                    b.group = Some(group.to_string());
                    b.prefix = prefix.to_string();
                    builds.push(b);
                    self.0.insert(sig, at);
                    at
                }
            };
            map[mi] = at;
            out.insert(local, at);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_from_points_and_overrides() {
        let p = vec![
            ("params.eta".to_string(), json!(1)),
            ("params.refine_map".to_string(), json!(true)),
            ("seed".to_string(), json!(3)),
        ];
        assert_eq!(point_name(&p), "eta=1,refine_map=true,seed=3");
        assert_eq!(
            overrides_name(&["params.eta=5".into(), "table1.seeds=100".into()]),
            "eta=5,table1.seeds=100"
        );
        assert_eq!(
            overrides_name(&["fig9_trial.matrix.trial={range: [0, 10]}".into()]),
            "fig9_trial.matrix.trial=range_0_10"
        );
        let long = overrides_name(&[format!("params.x={}", "a".repeat(200))]);
        assert!(long.len() < 80 && long.contains('~'), "{long}");
    }
}

//! What `exp plot` draws, computed from the locks and the store: an overlay (a matrix
//! stage's metric against one of its axes, one curve per experiment: the mean over the
//! instances at each axis value with its standard error) or a sweep's members' values over
//! its grid (a heat map). The drawing itself belongs to the caller.

use super::members::MemberBlocks;
use super::named::{ExpError, Sides};
use crate::kind::registry::Registry;
use crate::plan::PlanOptions;
use crate::plan::sweep::Sweep;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::Lock;
use crate::store::workspace::Workspace;
use serde_json::Value;
use std::collections::BTreeMap;

/// One curve: its experiment and its points (x, mean, standard error, how many values the
/// mean is of).
pub type Curve = (String, Vec<(f64, f64, f64, usize)>);

/// What an overlay asks for.
#[derive(Debug, Clone)]
pub struct OverlayRequest<'a> {
    /// The experiments and sweeps named (the baseline is always included first).
    pub names: &'a [String],
    pub stage: &'a str,
    pub metric: &'a str,
    /// The matrix axis of `stage` on the x axis.
    pub axis: &'a str,
    /// Every value is multiplied by this.
    pub scale: f64,
}

/// Why an experiment was left out of an overlay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LeftOut {
    /// Its lock has no such stage.
    NoStage,
    /// The per-instance metrics of the stage are not in the store.
    NotInStore,
    /// A member of a sweep named that neither `exp run` nor the baseline's run computed.
    NotComputed,
}

/// The overlay's data.
#[derive(Debug, Clone)]
pub struct Overlay {
    /// One curve per experiment that records the stage.
    pub curves: Vec<Curve>,
}

/// Where a curve's lock is read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    Baseline,
    /// An experiment run (its record under `experiments/`).
    Recorded,
    /// A member of a sweep named, without a record: the baseline's run may have computed it.
    SweepMember,
    /// A name that is neither the baseline nor an experiment run: a sweep member, or an error
    /// saying what it is not.
    Named,
}

/// The overlay's curves; `left_out` hears of each experiment left out, and why. A sweep
/// named stands for its members: each one's record, else its stages in the baseline's lock
/// (as `exp show SWEEP` reads them).
pub fn overlay(
    ws: &Workspace,
    reg: &Registry,
    req: &OverlayRequest,
    options: PlanOptions,
    left_out: &mut dyn FnMut(&str, LeftOut),
) -> Result<Overlay, EngineError> {
    let store = Store::open(&ws.store_dir);
    let mut sides = Sides::new(ws, reg, options);
    let mut out = Overlay { curves: Vec::new() };
    for (name, origin) in curve_names(ws, &mut sides, req.names)? {
        let Some(lock) = curve_lock(ws, &mut sides, &name, origin, left_out)? else {
            continue;
        };
        let Some(by_x) = experiment_values(&store, req, &name, &lock, left_out)? else {
            continue;
        };
        let mut points = Vec::new();
        for (x, vs) in &by_x {
            let (mean, se) = mean_and_standard_error(vs);
            points.push((*x, mean, se, vs.len()));
        }
        out.curves.push((name, points));
    }
    if out.curves.is_empty() {
        return Err(EngineError::Failed(format!(
            "nothing to plot: no experiment records `{}` with its per-instance metrics in the store",
            req.stage
        )));
    }
    Ok(out)
}

/// The curves' names, once each: the baseline; then for each name its experiments run (a
/// sweep's recorded members) and, for a declared sweep, its members in the sweep's order.
/// The baseline is planned only when a name is not an experiment run.
fn curve_names(
    ws: &Workspace,
    sides: &mut Sides,
    names: &[String],
) -> Result<Vec<(String, Origin)>, EngineError> {
    let recorded: Vec<String> = crate::record::experiment::list(ws)?
        .into_iter()
        .map(|e| e.meta.name)
        .collect();
    let mut out = vec![("baseline".to_string(), Origin::Baseline)];
    let push = |out: &mut Vec<(String, Origin)>, n: &str, origin| {
        if !out.iter().any(|(m, _)| m == n) {
            out.push((n.to_string(), origin));
        }
    };
    let names: Vec<&String> = if names.is_empty() {
        recorded.iter().collect()
    } else {
        names.iter().collect()
    };
    for n in names {
        if n == "baseline" {
            continue;
        }
        let prefix = format!("{n}/");
        let hits: Vec<&String> = recorded
            .iter()
            .filter(|e| *e == n || e.starts_with(&prefix))
            .collect();
        for h in &hits {
            push(&mut out, h, Origin::Recorded);
        }
        if hits.contains(&n) {
            continue;
        }
        match sides.sweep_members(n)? {
            Some(members) => {
                for m in members {
                    push(&mut out, &m, Origin::SweepMember);
                }
            }
            None if hits.is_empty() => push(&mut out, n, Origin::Named),
            None => {}
        }
    }
    Ok(out)
}

/// The lock a curve reads; None when it is left out (no lock yet, or a sweep's member not
/// computed).
fn curve_lock(
    ws: &Workspace,
    sides: &mut Sides,
    name: &str,
    origin: Origin,
    left_out: &mut dyn FnMut(&str, LeftOut),
) -> Result<Option<Lock>, EngineError> {
    match origin {
        Origin::Baseline => Ok(crate::store::locks::read_lock(ws, &mut |_| {})),
        Origin::Recorded => {
            let view = ws
                .for_experiment(name)
                .ok_or_else(|| EngineError::Usage(format!("`{name}` is not an experiment name")))?;
            Ok(crate::store::locks::read_lock(&view, &mut |_| {}))
        }
        Origin::SweepMember | Origin::Named => match sides.side(name) {
            Ok(side) => Ok(Some(side.lock)),
            Err(ExpError::NotComputed { .. }) if origin == Origin::SweepMember => {
                left_out(name, LeftOut::NotComputed);
                Ok(None)
            }
            Err(e) => Err(e.into()),
        },
    }
}

/// An experiment's scaled values of the metric, by axis value (in the order first seen).
type ByAxisValue = Vec<(f64, Vec<f64>)>;

/// The scaled values of the metric in one experiment's lock, by axis value; None when it is
/// left out.
fn experiment_values(
    store: &Store,
    req: &OverlayRequest,
    name: &str,
    lock: &Lock,
    left_out: &mut dyn FnMut(&str, LeftOut),
) -> Result<Option<ByAxisValue>, EngineError> {
    let (stage, metric, axis) = (req.stage, req.metric, req.axis);
    let Some(block) = lock.stage(stage) else {
        left_out(name, LeftOut::NoStage);
        return Ok(None);
    };
    if !block.is_matrix() {
        return Err(EngineError::Usage(format!(
            "stage `{stage}` is not a matrix stage; --by needs one of its matrix axes"
        )));
    }
    let Some(items) = crate::record::metrics::instance_metrics(block, store) else {
        left_out(name, LeftOut::NotInStore);
        return Ok(None);
    };
    let mut by_x: ByAxisValue = Vec::new();
    for (label, m) in &items {
        let x = axis_value(label, axis).ok_or_else(|| {
            EngineError::Usage(format!(
                "`{label}` has no numeric matrix value `{axis}`; --by takes a numeric axis of `{stage}`"
            ))
        })?;
        let Some(&v) = m.get(metric) else { continue };
        match by_x.iter_mut().find(|(bx, _)| *bx == x) {
            Some((_, vs)) => vs.push(v * req.scale),
            None => by_x.push((x, vec![v * req.scale])),
        }
    }
    if by_x.is_empty() {
        return Err(EngineError::Usage(format!(
            "no instance of `{stage}` in {name} records metric `{metric}`"
        )));
    }
    Ok(Some(by_x))
}

/// The mean and its standard error (0 for a single value).
fn mean_and_standard_error(vs: &[f64]) -> (f64, f64) {
    let n = vs.len() as f64;
    let mean = vs.iter().sum::<f64>() / n;
    let var = if vs.len() > 1 {
        vs.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, (var / n).sqrt())
}

/// The value of matrix key `axis` in an instance label `stage[k=v,...]`, as a number.
pub fn axis_value(label: &str, axis: &str) -> Option<f64> {
    let inner = label.rsplit_once('[')?.1.strip_suffix(']')?;
    inner.split(',').find_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        (k == axis).then(|| v.parse::<f64>().ok()).flatten()
    })
}

/// A sweep to draw as a heat map, and the grid keys across and down.
#[derive(Debug, Clone)]
pub struct HeatmapAxes {
    pub sweep: Sweep,
    pub x: String,
    pub y: Option<String>,
    /// Where the baseline's run computed each member's stages (in member order).
    pub members: Vec<MemberBlocks>,
}

/// The declared sweep `name` and its grid keys: `x` (default: its first) and `y` (default:
/// its second, if any), from the baseline's plan (planned once: it also says where the
/// baseline's run computed the members).
pub fn heatmap_axes(
    ws: &Workspace,
    reg: &Registry,
    name: &str,
    x: Option<&str>,
    y: Option<&str>,
    options: PlanOptions,
) -> Result<HeatmapAxes, EngineError> {
    let plan = crate::plan::load(&ws.pipeline_file, reg, &[], options)?;
    let sweep = plan
        .sweeps
        .iter()
        .find(|s| s.name == name)
        .ok_or_else(|| {
            EngineError::Usage(format!(
                "no sweep `{name}` under `experiments:` in {}; without --by, `exp plot` draws a sweep's heat map",
                plan.file
            ))
        })?;
    let keys = sweep.keys();
    let x = x.map(str::to_string).unwrap_or_else(|| keys[0].clone());
    let y = y.map(str::to_string).or_else(|| keys.get(1).cloned());
    for k in std::iter::once(&x).chain(y.iter()) {
        if !keys.contains(k) {
            return Err(EngineError::Usage(format!(
                "`{k}` is not a grid key of sweep `{name}` (keys: {})",
                keys.join(", ")
            )));
        }
    }
    Ok(HeatmapAxes {
        sweep: sweep.clone(),
        x,
        y,
        members: super::members::planned(&plan, |s| s.name == name),
    })
}

/// One member of a sweep: its grid point and its value of the metric (None: it has none).
#[derive(Debug, Clone)]
pub struct MemberValue {
    pub point: BTreeMap<String, Value>,
    pub value: Option<f64>,
}

/// Every member's value of `metric` (STAGE.METRIC) of the sweep of `axes`, in the sweep's
/// order, from its record or else from the baseline's run (as `exp show SWEEP` reads them,
/// see [`super::members`]). No member with any metrics is an error saying how to compute
/// them; members with metrics but not this one, an error naming the metrics they record.
pub fn member_values(
    ws: &Workspace,
    axes: &HeatmapAxes,
    metric: &str,
) -> Result<Vec<MemberValue>, EngineError> {
    let sweep = &axes.sweep;
    let store = Store::open(&ws.store_dir);
    let from_baseline = super::members::in_baseline(ws, &store, &axes.members);
    let mut seen = Vec::new();
    let mut values = Vec::new();
    for m in &sweep.members {
        let name = sweep.experiment_name(m);
        let metrics = crate::record::experiment::read(ws, &name)
            .ok()
            .map(|e| e.metrics)
            .filter(|ms| !ms.is_empty())
            .or_else(|| from_baseline.get(&name).cloned())
            .unwrap_or_default();
        let value = crate::record::metrics::flatten(&metrics)
            .get(metric)
            .copied();
        seen.push(metrics);
        values.push(MemberValue {
            point: m.point.iter().cloned().collect(),
            value,
        });
    }
    if values.iter().all(|v| v.value.is_none()) {
        let known = super::members::known_metrics(&seen);
        return Err(if known.is_empty() {
            EngineError::Failed(format!(
                "no member of sweep `{}` has been computed; run `pipeline exp run {}` (or `pipeline run`, when a stage reads the sweep)",
                sweep.name, sweep.name
            ))
        } else {
            EngineError::Usage(super::members::unknown_metric(
                metric,
                &format!("no member of sweep `{}`", sweep.name),
                &known,
            ))
        });
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_values_are_read_from_instance_labels() {
        assert_eq!(
            axis_value("fig9[error_rate=0.1,trial=7]", "error_rate"),
            Some(0.1)
        );
        assert_eq!(
            axis_value("fig9[error_rate=0.1,trial=7]", "trial"),
            Some(7.0)
        );
        assert_eq!(axis_value("fig9[error_rate=0.1]", "seed"), None);
        assert_eq!(axis_value("fig9", "trial"), None);
    }

    #[test]
    fn the_standard_error_is_of_the_mean() {
        assert_eq!(mean_and_standard_error(&[2.0]), (2.0, 0.0));
        let (m, se) = mean_and_standard_error(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        // sample variance 2, n 2: sqrt(2 / 2) = 1
        assert!((se - 1.0).abs() < 1e-12);
    }
}

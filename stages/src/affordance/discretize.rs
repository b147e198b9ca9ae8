//! `discretize`: one exact 1-D k-means per perception on the robot's own continuous trials
//! (`robotworld::ClusterModel::fit`), clusters named in centroid order; writes the discrete
//! trials in the Baltazar table form, the cluster model (so that demonstrations are later
//! discretized with the robot's own clusters) and a Markdown summary. With a `clusters`
//! input the given model is applied instead of fitted (new trials, the robot's own clusters).

use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use robotworld::{ClusterModel, DiscretizationSpec, Perception};
use serde::Deserialize;
use std::collections::BTreeMap;

use super::common::read_clusters;

/// Number of clusters per perception; absent entries keep the Baltazar counts.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClusterCounts {
    #[serde(rename = "ObjVel")]
    pub obj_vel: Option<usize>,
    #[serde(rename = "ObjHandVel")]
    pub obj_hand_vel: Option<usize>,
    #[serde(rename = "HandVel")]
    pub hand_vel: Option<usize>,
    #[serde(rename = "Contact")]
    pub contact: Option<usize>,
}

/// State names per perception, in centroid order; absent entries are derived from `k`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateNames {
    #[serde(rename = "ObjVel")]
    pub obj_vel: Option<Vec<String>>,
    #[serde(rename = "ObjHandVel")]
    pub obj_hand_vel: Option<Vec<String>>,
    #[serde(rename = "HandVel")]
    pub hand_vel: Option<Vec<String>>,
    #[serde(rename = "Contact")]
    pub contact: Option<Vec<String>>,
}

/// Params of `discretize`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscretizeParams {
    /// Clusters per perception (default ObjVel 3, ObjHandVel 3, HandVel 2, Contact 2).
    #[serde(default)]
    pub k: ClusterCounts,
    /// Names of the clusters, lowest centroid first (default: the Baltazar names
    /// slow/medium/fast, slow/fast, short/long; other k get first/medium/last or
    /// level1..levelk).
    #[serde(default)]
    pub states: StateNames,
}

impl ClusterCounts {
    fn get(&self, p: Perception) -> Option<usize> {
        match p {
            Perception::ObjVel => self.obj_vel,
            Perception::ObjHandVel => self.obj_hand_vel,
            Perception::HandVel => self.hand_vel,
            Perception::Contact => self.contact,
        }
    }
}

impl StateNames {
    fn get(&self, p: Perception) -> Option<&Vec<String>> {
        match p {
            Perception::ObjVel => self.obj_vel.as_ref(),
            Perception::ObjHandVel => self.obj_hand_vel.as_ref(),
            Perception::HandVel => self.hand_vel.as_ref(),
            Perception::Contact => self.contact.as_ref(),
        }
    }
}

/// Default names of `k` clusters of perception `p`.
fn default_names(p: Perception, k: usize) -> Vec<String> {
    let base = p.default_states();
    let first = base[0];
    let last = base[base.len() - 1];
    if k == base.len() {
        base.iter().map(|s| s.to_string()).collect()
    } else if k == 2 {
        vec![first.to_string(), last.to_string()]
    } else if k == 3 {
        vec![first.to_string(), "medium".to_string(), last.to_string()]
    } else {
        (1..=k).map(|i| format!("level{i}")).collect()
    }
}

/// The discretization spec the params describe.
pub fn spec_of(p: &DiscretizeParams) -> Result<DiscretizationSpec, StageError> {
    let mut names: BTreeMap<Perception, Vec<String>> = BTreeMap::new();
    for per in Perception::ALL {
        let given = p.states.get(per);
        let k = p.k.get(per);
        let list = match (given, k) {
            (Some(list), Some(k)) if list.len() != k => {
                return Err(StageError::new(format!(
                    "params: k.{name} is {k} but states.{name} lists {} names; give one name per cluster",
                    list.len(),
                    name = per.name()
                )));
            }
            (Some(list), _) => list.clone(),
            (None, Some(0)) => {
                return Err(StageError::new(format!(
                    "params: k.{} is 0; each perception needs at least one cluster",
                    per.name()
                )));
            }
            (None, Some(k)) => default_names(per, k),
            (None, None) => default_names(per, per.default_states().len()),
        };
        names.insert(per, list);
    }
    let take = |per: Perception| names.get(&per).cloned().unwrap_or_default();
    let spec = DiscretizationSpec {
        obj_vel: take(Perception::ObjVel),
        obj_hand_vel: take(Perception::ObjHandVel),
        hand_vel: take(Perception::HandVel),
        contact: take(Perception::Contact),
    };
    spec.validate()
        .map_err(|e| StageError::new(format!("params: {e}")))?;
    Ok(spec)
}

/// The stage kind.
pub struct Discretize;

impl Stage for Discretize {
    type Params = DiscretizeParams;
    const NAME: &'static str = "discretize";
    const VERSION: u32 = 2;
    const DOC: &'static str = "k-means per perception on the robot's own trials: discrete trials (Baltazar TSV), cluster model, summary";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one("trials", "continuous trials CSV (from simulate_trials)"),
        InputSpec::optional(
            "clusters",
            "an existing cluster model to apply instead of fitting one (e.g. new trials with the robot's own clusters)",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::published(
            "trials",
            "trials.tsv",
            "discrete trials, Baltazar table (Exp Action Color Shape Size ObjVel ObjHandVel HandVel Contact)",
        ),
        OutputSpec::published(
            "clusters",
            "clusters.json",
            "the cluster model: states and ascending centroids per perception",
        ),
        OutputSpec::published(
            "summary",
            "summary.md",
            "centroids, cluster sizes and effect-tuple counts per (action, shape, size)",
        ),
    ];

    fn validate(&self, p: &DiscretizeParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        for (name, k) in [
            ("k.ObjVel", p.k.obj_vel),
            ("k.ObjHandVel", p.k.obj_hand_vel),
            ("k.HandVel", p.k.hand_vel),
            ("k.Contact", p.k.contact),
        ] {
            if let Some(k) = k {
                crate::limits::clusters(&mut e, name, k);
            }
        }
        e
    }

    fn run(&self, p: DiscretizeParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let spec = spec_of(&p)?;
        let trials = robotworld::trials_from_csv(ctx.input_text("trials")?)
            .map_err(|e| ctx.input_error("trials", e))?;
        let model = if ctx.has_input("clusters") {
            // Applying a given model: its state names win over the params.
            read_clusters(ctx, "clusters")?
        } else {
            ClusterModel::fit(&trials, &spec).map_err(|e| ctx.input_error("trials", e))?
        };
        let spec = model.spec();
        let discrete = model.discretize(&trials);
        let summary = summary(&trials, &model, &discrete);
        ctx.output(
            "trials",
            robotworld::write_baltazar(&discrete, &spec).into_bytes(),
        )?;
        let mut json = model.to_json();
        json.push('\n');
        ctx.output("clusters", json.into_bytes())?;
        ctx.output("summary", summary.into_bytes())
    }
}

fn summary(
    trials: &[robotworld::Trial],
    model: &ClusterModel,
    discrete: &[robotworld::DiscreteTrial],
) -> String {
    let mut s = format!(
        "# Discretization of {} trials\n\nExact 1-D k-means per perception (robotworld::kmeans); clusters named in centroid order. A value gets the state of its nearest centroid.\n\n",
        trials.len()
    );
    s.push_str(
        "| perception | state | centroid | trials | min | max |\n|---|---|---:|---:|---:|---:|\n",
    );
    for (per, var) in Perception::ALL.into_iter().zip(&model.variables) {
        let unit = if per == Perception::Contact {
            "s"
        } else {
            "m/s"
        };
        for (k, state) in var.states.iter().enumerate() {
            let values: Vec<f64> = trials
                .iter()
                .zip(discrete)
                .filter(|(_, d)| d.effects.get(per) == k)
                .map(|(t, _)| t.effects.get(per))
                .collect();
            let (lo, hi) = values
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            let fmt = |v: f64| {
                if v.is_finite() {
                    format!("{} {unit}", figures::format_fixed(v, 3))
                } else {
                    "–".to_string()
                }
            };
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} |\n",
                per.name(),
                state,
                fmt(var.centroids[k]),
                values.len(),
                fmt(lo),
                fmt(hi)
            ));
        }
    }
    // Effect tuples per (action, shape, size), as docs/modelling.md §1 lists them for the real set.
    let spec = model.spec();
    let mut cells: BTreeMap<(usize, usize, usize), BTreeMap<String, usize>> = BTreeMap::new();
    for d in discrete {
        let code = robotworld::calibration::effect_code(&d.effects, &spec);
        *cells
            .entry((d.action.index(), d.shape.index(), d.size.index()))
            .or_default()
            .entry(code)
            .or_default() += 1;
    }
    s.push_str("\n## Effect tuples per (action, shape, size)\n\nCode: first letters of ObjVel, ObjHandVel, HandVel, Contact (Contact upper case), e.g. msfL = ObjVel medium, ObjHandVel slow, HandVel fast, Contact long.\n\n| action | shape | size | n | effect tuple counts |\n|---|---|---|---:|---|\n");
    for ((a, sh, sz), counts) in &cells {
        let n: usize = counts.values().sum();
        let mut list: Vec<(&String, &usize)> = counts.iter().collect();
        // Most frequent first; ties by code.
        list.sort_by(|x, y| y.1.cmp(x.1).then(x.0.cmp(y.0)));
        let text: Vec<String> = list.iter().map(|(c, k)| format!("{c} {k}")).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {n} | {} |\n",
            robotworld::Action::ALL[*a].name(),
            robotworld::Shape::ALL[*sh].name(),
            robotworld::Size::ALL[*sz].name(),
            text.join(", ")
        ));
    }
    s
}

//! `recognition`: action recognition with the learned affordance network (paper Sec. IV–V),
//! `argmax_a P(A = a | effects [, object])`, in two conditions:
//!
//! * **own view**: the robot's own trials, leave-one-out (the parameters are refitted without
//!   the held-out trial, the structure stays);
//! * **external view**: a demonstrator simulated by `robotworld` performs each action on
//!   objects drawn by the world's design; the viewpoint model distorts the perceived effects
//!   (`robotworld::Viewpoint`), the robot discretizes them with its *own* cluster model and
//!   recognises the action. Errors come from the viewpoint only: no label is ever flipped.
//!
//! Each condition is evaluated from the effects alone and from effects plus the object.

use bayesnet::{Dataset, Network, Prior};
use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{BarChart, BarGroup, Heatmap, Table};
use rand::Rng;
use robotworld::{ClusterModel, Perception, Viewpoint, World};
use serde::Deserialize;

use super::common::{figure_error, read_clusters, read_network, read_trials, read_world};
use super::infer::{Affordances, RecognitionEvidence, argmax};
use crate::outputs::{figure_outputs, joined, output_figure};

/// Params of `recognition`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecognitionParams {
    /// Demonstrations per action seen from the external view (default 1000).
    #[serde(default = "default_per_action")]
    pub demonstrations_per_action: usize,
    /// The demonstrator and viewpoint; default: the world's `viewpoint:` section.
    #[serde(default)]
    pub viewpoint: Option<Viewpoint>,
    /// The evidence whose external-view errors are checked against `band` and drawn as
    /// heatmaps (default `effects`, as the paper: "classified ... according to the observed
    /// effects"; both evidences are always reported).
    #[serde(default = "default_primary")]
    pub primary: RecognitionEvidence,
    /// The paper's error band for the external view, as fractions (default [0.10, 0.15]).
    #[serde(default = "default_band")]
    pub band: [f64; 2],
    /// Run the own-view leave-one-out (default true).
    #[serde(default = "yes")]
    pub leave_one_out: bool,
}

fn default_per_action() -> usize {
    1000
}
fn default_primary() -> RecognitionEvidence {
    RecognitionEvidence::Effects
}
fn default_band() -> [f64; 2] {
    [0.10, 0.15]
}
fn yes() -> bool {
    true
}

/// Maps the cluster model's state names onto the network's states, per perception.
pub struct EffectStates {
    map: Vec<Vec<usize>>,
}

impl EffectStates {
    /// Every cluster state must be a state of the network's effect variable of that name.
    pub fn new(aff: &Affordances<'_>, clusters: &ClusterModel) -> Result<Self, StageError> {
        let mut map = Vec::with_capacity(4);
        for (k, var) in clusters.variables.iter().enumerate() {
            let v = aff.effects[k];
            let mut m = Vec::with_capacity(var.states.len());
            for s in &var.states {
                m.push(aff.state(v, s, " (a state of the cluster model)").map_err(|e| {
                    StageError::new(format!(
                        "the cluster model does not fit the network: {e}; discretize and learn from the same trials"
                    ))
                })?);
            }
            map.push(m);
        }
        Ok(EffectStates { map })
    }

    /// Discretizes continuous effects with the robot's clusters, as network state indices.
    pub fn discretize(&self, clusters: &ClusterModel, effects: &robotworld::Effects) -> [usize; 4] {
        let d = clusters.assign(effects);
        let mut out = [0; 4];
        for p in Perception::ALL {
            out[p.index()] = self.map[p.index()][d.get(p)];
        }
        out
    }
}

/// The object's (Color, Shape, Size) as network states.
pub fn object_states(
    aff: &Affordances<'_>,
    colour: robotworld::Colour,
    shape: robotworld::Shape,
    size: robotworld::Size,
) -> Result<[usize; 3], StageError> {
    let [c, sh, sz] = aff.features;
    Ok([
        aff.state(c, colour.name(), " (object colour)")?,
        aff.state(sh, shape.name(), " (object shape)")?,
        aff.state(sz, size.name(), " (object size)")?,
    ])
}

/// A confusion matrix over the network's action states: `counts[true][recognised]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Confusion {
    pub counts: Vec<Vec<u64>>,
}

impl Confusion {
    pub fn new(k: usize) -> Self {
        Confusion {
            counts: vec![vec![0; k]; k],
        }
    }
    pub fn add(&mut self, truth: usize, got: usize) {
        self.counts[truth][got] += 1;
    }
    pub fn n(&self, a: usize) -> u64 {
        self.counts[a].iter().sum()
    }
    /// Fraction of the trials of `a` recognised as something else (0 with no trials).
    pub fn error(&self, a: usize) -> f64 {
        let n = self.n(a);
        if n == 0 {
            0.0
        } else {
            (n - self.counts[a][a]) as f64 / n as f64
        }
    }
    pub fn total_error(&self) -> f64 {
        let n: u64 = self.counts.iter().flatten().sum();
        let ok: u64 = (0..self.counts.len()).map(|a| self.counts[a][a]).sum();
        if n == 0 {
            0.0
        } else {
            (n - ok) as f64 / n as f64
        }
    }
}

/// Recognition results of one condition, one confusion matrix per evidence.
pub struct Condition {
    pub key: &'static str,
    pub label: &'static str,
    pub by_evidence: Vec<(RecognitionEvidence, Confusion)>,
}

impl Condition {
    /// No trial recognised yet, over `actions` action states.
    fn new(key: &'static str, label: &'static str, actions: usize) -> Self {
        Condition {
            key,
            label,
            by_evidence: RecognitionEvidence::ALL
                .iter()
                .map(|&e| (e, Confusion::new(actions)))
                .collect(),
        }
    }

    /// Counts one trial of action `truth` as `aff` recognises it from `effects`, and from
    /// `effects` with the `object`, under every evidence.
    fn recognise(
        &mut self,
        aff: &Affordances<'_>,
        effects: &[usize; 4],
        object: [Option<usize>; 3],
        truth: usize,
    ) -> Result<(), StageError> {
        for (ev, c) in self.by_evidence.iter_mut() {
            let post = match ev {
                RecognitionEvidence::Effects => aff.action_posterior(effects, None)?,
                RecognitionEvidence::EffectsAndObject => {
                    aff.action_posterior(effects, Some(object))?
                }
            };
            c.add(truth, argmax(&post));
        }
        Ok(())
    }
}

/// Own-view leave-one-out: refit the parameters of `net`'s structure without each trial.
pub fn leave_one_out(net: &Network, data: &Dataset) -> Result<Condition, StageError> {
    let prior = net.prior().unwrap_or(Prior::Bdeu { ess: 1.0 });
    let probe = Affordances::new(net)?;
    let mut condition = Condition::new(
        "own_view_loo",
        "own view (leave-one-out)",
        probe.card(probe.action),
    );
    let n = data.n_rows();
    let mut rows: Vec<usize> = Vec::with_capacity(n.saturating_sub(1));
    for held in 0..n {
        rows.clear();
        rows.extend((0..n).filter(|&r| r != held));
        let rest = data
            .select_rows(&rows)
            .map_err(|e| StageError::new(e.to_string()))?;
        let fold = Network::fit(net.dag(), &rest, prior).map_err(|e| {
            StageError::new(format!("leave-one-out fit without trial {}: {e}", held + 1))
        })?;
        let aff = Affordances::new(&fold)?;
        let effects = aff.effects.map(|v| data.value(held, v));
        let object = aff.features.map(|v| Some(data.value(held, v)));
        condition.recognise(&aff, &effects, object, data.value(held, aff.action))?;
    }
    Ok(condition)
}

/// External view: `per_action` demonstrations of every action the design uses.
pub fn external_view<R: Rng + ?Sized>(
    aff: &Affordances<'_>,
    clusters: &ClusterModel,
    world: &World,
    viewpoint: &Viewpoint,
    per_action: usize,
    rng: &mut R,
) -> Result<Condition, StageError> {
    let states = EffectStates::new(aff, clusters)?;
    let demos = robotworld::simulate_demonstrations(world, viewpoint, per_action, rng)
        .map_err(|e| StageError::new(format!("simulating demonstrations: {e}")))?;
    let mut condition = Condition::new(
        "external_view",
        "external view (simulated demonstrator)",
        aff.card(aff.action),
    );
    for d in &demos {
        let effects = states.discretize(clusters, &d.effects);
        let object = object_states(aff, d.colour, d.shape, d.size)?.map(Some);
        let truth = aff.state(aff.action, d.action.name(), " (demonstrated action)")?;
        condition.recognise(aff, &effects, object, truth)?;
    }
    Ok(condition)
}

/// The stage kind.
pub struct Recognition;

const OUTPUTS: &[OutputSpec] = &joined::<_, 9>(&[
    &[
        OutputSpec::published(
            "confusion",
            "confusion.csv",
            "condition,evidence,true_action,<recognised counts per action>,n,error",
        ),
        OutputSpec::published(
            "errors",
            "errors.csv",
            "condition,evidence,action,n,errors,error,in_band",
        ),
        OutputSpec::published(
            "markdown",
            "recognition.md",
            "confusion matrices and errors per action for every condition, the band check",
        ),
    ],
    &figure_outputs(
        ["error_svg", "error_png"],
        ["errors.svg", "errors.png"],
        "bar chart of the error per action and condition with the paper's 10–15 % band",
    ),
    &figure_outputs(
        ["external_svg", "external_png"],
        ["confusion_external.svg", "confusion_external.png"],
        "heatmap of the external-view confusion matrix (primary evidence)",
    ),
    &figure_outputs(
        ["own_svg", "own_png"],
        ["confusion_own.svg", "confusion_own.png"],
        "heatmap of the own-view leave-one-out confusion matrix (primary evidence)",
    ),
]);

impl Stage for Recognition {
    type Params = RecognitionParams;
    const NAME: &'static str = "recognition";
    const VERSION: u32 = 1;
    const DOC: &'static str = "action recognition with the network: own trials leave-one-out, and a demonstrator seen from an external viewpoint";
    const INPUTS: &'static [InputSpec] = &[
        super::common::NETWORK_INPUT,
        InputSpec::one(
            "trials",
            "the robot's own discrete trials (the network's training set) for leave-one-out",
        ),
        InputSpec::optional(
            "clusters",
            "the robot's own cluster model (discretize); without it (and world) only the own view is evaluated",
        ),
        InputSpec::optional(
            "world",
            "world declaration with the viewpoint section (datasets/world.yaml), for the external view",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = OUTPUTS;

    fn validate(&self, p: &RecognitionParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::repetitions(
            &mut e,
            "demonstrations_per_action",
            p.demonstrations_per_action,
            "simulated demonstrations per action",
        );
        crate::limits::probability(&mut e, "band[0]", p.band[0]);
        crate::limits::probability(&mut e, "band[1]", p.band[1]);
        e
    }

    fn run(&self, p: RecognitionParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        check_params(&p)?;
        let net = read_network(ctx, "network")?;
        let data = read_trials(ctx, "trials", net.variables())?;
        let aff = Affordances::new(&net)?;
        let simulated = external_setup(ctx, &p)?;
        let mut conditions = Vec::new();
        if p.leave_one_out {
            conditions.push(leave_one_out(&net, &data)?);
        }
        if let Some((clusters, viewpoint, world)) = &simulated {
            let mut rng = ctx.rng();
            conditions.push(external_view(
                &aff,
                clusters,
                world,
                viewpoint,
                p.demonstrations_per_action,
                &mut rng,
            )?);
        }
        if conditions.is_empty() {
            return Err(StageError::new(
                "nothing to evaluate: `leave_one_out` is false and the external view is not connected (clusters, world)",
            ));
        }
        let actions: Vec<String> = aff.states(aff.action).to_vec();
        let in_band = |e: f64| e >= p.band[0] - 1e-12 && e <= p.band[1] + 1e-12;
        let primary = |key: &str| {
            conditions
                .iter()
                .find(|c| c.key == key)
                .and_then(|c| c.by_evidence.iter().find(|(e, _)| *e == p.primary))
                .map(|(_, conf)| conf.clone())
        };
        let (external, own) = (primary("external_view"), primary("own_view_loo"));
        error_metrics(ctx, &conditions, &actions, external.as_ref(), &in_band);
        let (confusion_csv, errors_csv) = tables(&conditions, &actions, &in_band)?;
        let markdown = markdown(
            &conditions,
            &actions,
            &p,
            external.as_ref(),
            simulated.as_ref().map(|s| &s.1),
            &in_band,
        );
        let bars = bar_chart(&conditions, &actions, &p);
        let [external_heat, own_heat] =
            confusion_heatmaps(&actions, &p, external.as_ref(), own.as_ref());
        ctx.output("confusion", confusion_csv.into_bytes())?;
        ctx.output("errors", errors_csv.into_bytes())?;
        ctx.output("markdown", markdown.into_bytes())?;
        let size = (560, 480);
        let chart_error = figure_error("the error chart");
        output_figure(
            ctx,
            "error_svg",
            "error_png",
            &bars,
            (720, 480),
            chart_error,
        )?;
        let error = figure_error("the external confusion matrix");
        output_figure(
            ctx,
            "external_svg",
            "external_png",
            &external_heat,
            size,
            error,
        )?;
        let error = figure_error("the own-view confusion matrix");
        output_figure(ctx, "own_svg", "own_png", &own_heat, size, error)
    }
}

/// The run-time checks of the params the evaluation depends on.
fn check_params(p: &RecognitionParams) -> Result<(), StageError> {
    if p.demonstrations_per_action == 0 {
        return Err(StageError::new(
            "param `demonstrations_per_action` is 0; demonstrate each action at least once",
        ));
    }
    if !(0.0 <= p.band[0] && p.band[0] <= p.band[1] && p.band[1] <= 1.0) {
        return Err(StageError::new(format!(
            "param `band`: [{}, {}] is not a range of fractions [low, high] within [0, 1]",
            p.band[0], p.band[1]
        )));
    }
    Ok(())
}

/// The external view's setup when `clusters` and `world` are connected: the robot's
/// cluster model, the viewpoint (the params' or the world's) and the world.
fn external_setup(
    ctx: &StageContext<'_>,
    p: &RecognitionParams,
) -> Result<Option<(ClusterModel, Viewpoint, World)>, StageError> {
    match (ctx.has_input("clusters"), ctx.has_input("world")) {
        (true, true) => {
            let world = read_world(ctx, "world")?;
            Ok(Some((
                read_clusters(ctx, "clusters")?,
                p.viewpoint.unwrap_or(world.viewpoint),
                world,
            )))
        }
        (false, false) => Ok(None),
        _ => Err(StageError::new(
            "the external view needs both the `clusters` and the `world` input; connect both or neither",
        )),
    }
}

/// The error per action and in total of every condition and evidence, and whether every
/// demonstrated action of the external view (primary evidence) is in the band.
fn error_metrics(
    ctx: &mut StageContext<'_>,
    conditions: &[Condition],
    actions: &[String],
    external: Option<&Confusion>,
    in_band: &dyn Fn(f64) -> bool,
) {
    for c in conditions {
        for (ev, conf) in &c.by_evidence {
            for (a, name) in actions.iter().enumerate() {
                ctx.metric(&format!("{}.{}.{name}", c.key, ev.name()), conf.error(a));
            }
            ctx.metric(
                &format!("{}.{}.total", c.key, ev.name()),
                conf.total_error(),
            );
        }
    }
    if let Some(external) = external {
        let demonstrated: Vec<usize> = (0..actions.len()).filter(|&a| external.n(a) > 0).collect();
        let all_in_band = demonstrated.iter().all(|&a| in_band(external.error(a)));
        ctx.metric("external_all_in_band", if all_in_band { 1.0 } else { 0.0 });
    }
}

/// The heat maps of the external-view and the own-view confusion matrix (primary
/// evidence), empty where the condition was not evaluated.
fn confusion_heatmaps(
    actions: &[String],
    p: &RecognitionParams,
    external: Option<&Confusion>,
    own: Option<&Confusion>,
) -> [Heatmap; 2] {
    let k = actions.len();
    let counts =
        |c: Option<&Confusion>| c.map_or_else(|| vec![vec![0; k]; k], |c| c.counts.clone());
    let external_heat = Heatmap::confusion(
        match external {
            Some(_) => format!(
                "External view, {} (n = {} per action)",
                p.primary.label(),
                p.demonstrations_per_action
            ),
            None => "External view: not evaluated (no clusters and world connected)".to_string(),
        },
        actions,
        &counts(external),
    )
    .axis_titles("recognised action", "demonstrated action");
    let own_heat = Heatmap::confusion(
        if own.is_some() {
            format!("Own view, leave-one-out, {}", p.primary.label())
        } else {
            "Own view: not evaluated (leave_one_out is false)".to_string()
        },
        actions,
        &counts(own),
    )
    .axis_titles("recognised action", "performed action");
    [external_heat, own_heat]
}

fn pct(e: f64) -> String {
    format!("{} %", figures::format_fixed(100.0 * e, 1))
}

fn tables(
    conditions: &[Condition],
    actions: &[String],
    in_band: &dyn Fn(f64) -> bool,
) -> Result<(String, String), StageError> {
    let mut header = vec![
        "condition".to_string(),
        "evidence".into(),
        "true_action".into(),
    ];
    header.extend(actions.iter().map(|a| format!("recognised_{a}")));
    header.push("n".into());
    header.push("error".into());
    let mut conf_t = Table::new(header);
    let mut err_t = Table::new([
        "condition",
        "evidence",
        "action",
        "n",
        "errors",
        "error",
        "in_band",
    ]);
    let te = |e: figures::FigureError| StageError::new(format!("recognition tables: {e}"));
    for c in conditions {
        for (ev, conf) in &c.by_evidence {
            for (a, name) in actions.iter().enumerate() {
                let mut row = vec![c.key.to_string(), ev.name().to_string(), name.clone()];
                row.extend(conf.counts[a].iter().map(|k| k.to_string()));
                row.push(conf.n(a).to_string());
                row.push(format!("{}", conf.error(a)));
                conf_t.push_row(row).map_err(te)?;
                let n = conf.n(a);
                err_t
                    .push_row([
                        c.key.to_string(),
                        ev.name().to_string(),
                        name.clone(),
                        n.to_string(),
                        (n - conf.counts[a][a]).to_string(),
                        format!("{}", conf.error(a)),
                        (in_band(conf.error(a)) as u8).to_string(),
                    ])
                    .map_err(te)?;
            }
        }
    }
    Ok((conf_t.to_csv(), err_t.to_csv()))
}

fn markdown(
    conditions: &[Condition],
    actions: &[String],
    p: &RecognitionParams,
    external: Option<&Confusion>,
    viewpoint: Option<&Viewpoint>,
    in_band: &dyn Fn(f64) -> bool,
) -> String {
    let band = format!("{}–{} %", 100.0 * p.band[0], 100.0 * p.band[1]);
    let mut s = String::from(
        "# Action recognition with the affordance network\n\nRule: recognised action = argmax_a P(A = a | effects [, object]) (paper Sec. IV).\n\n",
    );
    if let (Some(external), Some(v)) = (external, viewpoint) {
        let shown: Vec<usize> = (0..actions.len()).filter(|&a| external.n(a) > 0).collect();
        let errs: Vec<String> = shown
            .iter()
            .map(|&a| format!("{} {}", actions[a], pct(external.error(a))))
            .collect();
        let all_in_band = shown.iter().all(|&a| in_band(external.error(a)));
        s.push_str(&format!(
            "**External view, {}:** {}. Paper: {band} for every action. All actions in the band: **{}**.\n\n",
            p.primary.label(),
            errs.join(", "),
            if all_in_band { "yes" } else { "no" }
        ));
        s.push_str(&format!(
            "Viewpoint: demonstrator speed {} (grasp × {}, tap × {}, touch × {}), hold × {}; perspective scale {} · cos(N({}°, {}°)); velocity noise log-sd {} + {} m/s; contact noise log-sd {} + {} s. No labels are flipped: every error comes from these distortions.\n\n",
            v.demonstrator.speed,
            v.demonstrator.action_speed.grasp,
            v.demonstrator.action_speed.tap,
            v.demonstrator.action_speed.touch,
            v.demonstrator.hold,
            v.perspective.distance_ratio,
            v.perspective.view_angle_deg,
            v.perspective.angle_sd_deg,
            v.noise.velocity_log_sd,
            v.noise.velocity_sd_m_s,
            v.noise.contact_log_sd,
            v.noise.contact_sd_s
        ));
    } else {
        s.push_str("External view not evaluated (connect `clusters` and `world`).\n\n");
    }
    let undrawn = undrawn_conditions(conditions);
    if !undrawn.is_empty() {
        s.push_str(&format!(
            "The error chart leaves out the {}: its errors are 0 for every action and \
             evidence (tables below).\n\n",
            undrawn.join(" and the ")
        ));
    }
    for c in conditions {
        s.push_str(&format!("## {}\n\n", c.label));
        for (ev, conf) in &c.by_evidence {
            s.push_str(&format!("### {}\n\n| true \\ recognised |", ev.label()));
            for a in actions {
                s.push_str(&format!(" {a} |"));
            }
            s.push_str(" n | error |\n|---|");
            for _ in actions {
                s.push_str("---:|");
            }
            s.push_str("---:|---:|\n");
            for (a, name) in actions.iter().enumerate() {
                s.push_str(&format!("| {name} |"));
                for k in &conf.counts[a] {
                    s.push_str(&format!(" {k} |"));
                }
                s.push_str(&format!(" {} | {} |\n", conf.n(a), pct(conf.error(a))));
            }
            s.push_str(&format!("\nOverall error {}.\n\n", pct(conf.total_error())));
        }
    }
    s
}

/// The conditions the error chart draws: a condition whose errors are all 0 (the own view,
/// leave-one-out, on noise-free trials) would add only empty bars; it is left out (and said
/// so in the Markdown, see [`undrawn_conditions`]) unless it is the only one.
fn drawn_conditions(conditions: &[Condition]) -> Vec<&Condition> {
    let nonzero: Vec<&Condition> = conditions
        .iter()
        .filter(|c| {
            c.by_evidence
                .iter()
                .any(|(_, conf)| conf.total_error() > 0.0)
        })
        .collect();
    if nonzero.is_empty() {
        conditions.iter().collect()
    } else {
        nonzero
    }
}

/// Labels of the conditions the error chart leaves out.
fn undrawn_conditions(conditions: &[Condition]) -> Vec<&'static str> {
    let drawn = drawn_conditions(conditions);
    conditions
        .iter()
        .filter(|c| !drawn.iter().any(|d| d.key == c.key))
        .map(|c| c.label)
        .collect()
}

fn bar_chart(conditions: &[Condition], actions: &[String], p: &RecognitionParams) -> BarChart {
    let mut chart = BarChart::new(
        "Action recognition error per action",
        "action",
        "error (%)",
        actions.to_vec(),
    );
    for c in drawn_conditions(conditions) {
        for (ev, conf) in &c.by_evidence {
            let name = match c.key {
                "own_view_loo" => format!("own view (LOO), {}", ev.label()),
                _ => format!("external view, {}", ev.label()),
            };
            let values = (0..actions.len()).map(|a| 100.0 * conf.error(a)).collect();
            chart = chart.with_group(BarGroup::new(name, values));
        }
    }
    chart = chart.with_band(
        100.0 * p.band[0],
        100.0 * p.band[1],
        format!("paper: {}–{} %", 100.0 * p.band[0], 100.0 * p.band[1]),
    );
    chart.value_decimals = Some(1);
    chart.legend = figures::LegendPosition::UpperLeft;
    // Headroom so that the legend sits above the bars.
    let highest = chart
        .groups
        .iter()
        .flat_map(|g| g.values.iter().copied())
        .fold(100.0 * p.band[1], f64::max);
    chart.y_range = Some((0.0, (1.8 * highest).ceil()));
    chart
}

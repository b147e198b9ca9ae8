//! `learn_affordances`: the affordance network from discrete trials. Structure by
//! constrained structure MCMC (`bayesnet::mcmc`, actions and object features forced to be
//! root nodes, docs/modelling.md §1) or a fixed structure (S1, S2 or a list of arcs); parameters
//! by the Dirichlet posterior mean (`bayesnet::Network::fit`). Writes the network (JSON and
//! BIF), edge posteriors, a Fig. 4-style drawing (DOT and SVG), a summary and the table of
//! the three uses of Fig. 2 for every object and action.

use bayesnet::{
    Constraints, Dag, Dataset, McmcConfig, McmcResult, Network, Prior, Score, Variable,
};
use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{GraphDrawing, Table};
use serde::Deserialize;
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use std::fmt;

use super::common::{
    ACTION, EFFECTS, OBJECT_FEATURES, figure_error, p3, read_clusters, read_trials, trial_variables,
};
use super::infer::{Affordances, argmax};
use crate::outputs::{described_figure_outputs, joined};

/// Where the structure comes from.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum StructureSpec {
    /// Constrained structure MCMC.
    #[default]
    Mcmc,
    /// S1 of docs/modelling.md §1 (the M08-era structure).
    S1,
    /// S2 of docs/modelling.md §1 (S12's "learned from data").
    S2,
    /// A list of arcs `[from, to]` by variable name.
    Arcs(Vec<(String, String)>),
}

impl<'de> Deserialize<'de> for StructureSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        const EXPECTED: &str = "`mcmc`, `S1`, `S2` or a list of arcs [from, to]";
        impl<'de> Visitor<'de> for V {
            type Value = StructureSpec;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(EXPECTED)
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<StructureSpec, E> {
                match s {
                    "mcmc" => Ok(StructureSpec::Mcmc),
                    "S1" | "s1" => Ok(StructureSpec::S1),
                    "S2" | "s2" => Ok(StructureSpec::S2),
                    other => Err(E::custom(format!(
                        "unknown structure `{other}`; expected {EXPECTED}"
                    ))),
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<StructureSpec, A::Error> {
                let mut arcs = Vec::new();
                while let Some((a, b)) = seq.next_element::<(String, String)>()? {
                    arcs.push((a, b));
                }
                Ok(StructureSpec::Arcs(arcs))
            }
        }
        d.deserialize_any(V)
    }
}

impl StructureSpec {
    fn label(&self) -> &'static str {
        match self {
            StructureSpec::Mcmc => "structure MCMC",
            StructureSpec::S1 => "fixed structure S1",
            StructureSpec::S2 => "fixed structure S2",
            StructureSpec::Arcs(_) => "fixed structure (arcs given)",
        }
    }
}

/// Which sampled graph becomes the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Select {
    /// The highest-scoring graph the chain visited.
    #[default]
    Map,
    /// The graph sampled most often.
    MostFrequent,
}

/// Structure-MCMC settings (docs/modelling.md §1 defaults).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct McmcParams {
    pub steps: usize,
    pub burn_in: usize,
    pub thin: usize,
    /// Structure score (default BDeu with ESS 1).
    pub score: Score,
    /// Default: Action, Color, Shape and Size are root nodes.
    pub constraints: Constraints,
    pub select: Select,
}

impl Default for McmcParams {
    fn default() -> Self {
        McmcParams {
            steps: 20_000,
            burn_in: 2_000,
            thin: 1,
            score: Score::Bdeu { ess: 1.0 },
            constraints: bayesnet::affordance::root_constraints(),
            select: Select::Map,
        }
    }
}

/// Params of `learn_affordances`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnParams {
    /// `mcmc` (default), `S1`, `S2` or a list of arcs.
    #[serde(default)]
    pub structure: StructureSpec,
    #[serde(default)]
    pub mcmc: McmcParams,
    /// Dirichlet prior of the parameters (default BDeu with ESS 1; or `{kind: k2}`).
    #[serde(default)]
    pub prior: Prior,
}

/// The structure learned or given, with what MCMC found.
pub struct Learned {
    pub dag: Dag,
    pub mcmc: Option<McmcResult>,
}

/// Finds the structure the params ask for.
pub fn learn_structure<R: rand::Rng + ?Sized>(
    p: &LearnParams,
    data: &Dataset,
    rng: &mut R,
) -> Result<Learned, StageError> {
    let vars = data.variables();
    let fixed = |r: bayesnet::Result<Dag>| {
        r.map_err(|e| StageError::new(format!("param `structure`: {e}")))
    };
    Ok(match &p.structure {
        StructureSpec::S1 => Learned {
            dag: fixed(bayesnet::affordance::structure_s1(vars))?,
            mcmc: None,
        },
        StructureSpec::S2 => Learned {
            dag: fixed(bayesnet::affordance::structure_s2(vars))?,
            mcmc: None,
        },
        StructureSpec::Arcs(arcs) => Learned {
            dag: fixed(Dag::from_named_arcs(vars, arcs))?,
            mcmc: None,
        },
        StructureSpec::Mcmc => {
            let config = McmcConfig {
                steps: p.mcmc.steps,
                burn_in: p.mcmc.burn_in,
                thin: p.mcmc.thin,
                score: p.mcmc.score,
                constraints: p.mcmc.constraints.clone(),
                ..McmcConfig::default()
            };
            let r = bayesnet::mcmc(data, &config, rng)
                .map_err(|e| StageError::new(format!("param `mcmc`: {e}")))?;
            let dag = match p.mcmc.select {
                Select::Map => r.map_dag.clone(),
                Select::MostFrequent => r.most_frequent_dag.clone(),
            };
            Learned { dag, mcmc: Some(r) }
        }
    })
}

/// The stage kind.
pub struct LearnAffordances;

const OUTPUTS: &[OutputSpec] = &joined::<_, 9>(&[
    &[
        OutputSpec::published(
            "network",
            "network.json",
            "the network in the bayesnet::Network JSON form (with counts and prior: updatable)",
        ),
        OutputSpec::published("bif", "network.bif", "the network as BIF"),
        OutputSpec::published(
            "edges",
            "edge_posteriors.csv",
            "from,to,posterior,in_network for every ordered pair (fixed structures: 1/0)",
        ),
        OutputSpec::published(
            "dot",
            "network.dot",
            "the network graph as Graphviz DOT, grouped as in Fig. 4",
        ),
    ],
    &described_figure_outputs(
        ["svg", "png"],
        ["network.svg", "network.png"],
        [
            "layered drawing of the network in the manner of the paper's Fig. 4",
            "the same drawing as PNG",
        ],
    ),
    &[
        OutputSpec::published(
            "summary",
            "summary.md",
            "structure, log marginal likelihoods, Color isolated or not, MAP vs most frequent",
        ),
        OutputSpec::published(
            "uses_csv",
            "uses.csv",
            "Fig. 2 uses per object and action: effect prediction, action recognition, object selection",
        ),
        OutputSpec::published("uses_md", "uses.md", "the same as Markdown tables"),
    ],
]);

impl Stage for LearnAffordances {
    type Params = LearnParams;
    const NAME: &'static str = "learn_affordances";
    const VERSION: u32 = 2;
    const DOC: &'static str = "affordance network from discrete trials: constrained structure MCMC or S1/S2/arcs, Dirichlet parameters";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one(
            "trials",
            "discrete trials, Baltazar TSV (from discretize or import_trials)",
        ),
        InputSpec::optional(
            "clusters",
            "cluster model (from discretize): declares the effect states; default the Baltazar names",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = OUTPUTS;

    fn validate(&self, p: &LearnParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        match &p.structure {
            StructureSpec::Mcmc => crate::limits::mcmc(&mut e, p.mcmc.steps, p.mcmc.thin),
            StructureSpec::Arcs(arcs) => {
                if let Err(err) = Dag::from_named_arcs(&bayesnet::affordance::variables(), arcs) {
                    e.push(ParamError::new("structure", err.to_string()));
                }
            }
            StructureSpec::S1 | StructureSpec::S2 => {}
        }
        e
    }

    fn run(&self, p: LearnParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let clusters = if ctx.has_input("clusters") {
            Some(read_clusters(ctx, "clusters")?)
        } else {
            None
        };
        let variables = trial_variables(clusters.as_ref());
        let data = read_trials(ctx, "trials", &variables)?;
        if data.n_rows() == 0 {
            return Err(ctx.input_error("trials", "the table has no trials"));
        }
        let mut rng = ctx.rng();
        let learned = learn_structure(&p, &data, &mut rng)?;
        let net = Network::fit(&learned.dag, &data, p.prior)
            .map_err(|e| StageError::new(format!("fitting the parameters: {e}")))?;
        let posterior = edge_posterior(&learned);
        let aff = Affordances::new(&net)?;

        let score = p.mcmc.score;
        let log_ml = score
            .log_marginal_likelihood(&learned.dag, &data)
            .map_err(|e| StageError::new(format!("scoring: {e}")))?;
        let color = data
            .var_index("Color")
            .map_err(|e| StageError::new(e.to_string()))?;
        let color_isolated =
            learned.dag.parents(color).is_empty() && learned.dag.children(color).is_empty();
        ctx.metric("log_marginal_likelihood", log_ml);
        ctx.metric("color_isolated", if color_isolated { 1.0 } else { 0.0 });
        ctx.metric("arcs", learned.dag.n_arcs() as f64);
        if let Some(r) = &learned.mcmc {
            ctx.metric("mcmc_acceptance", r.acceptance_rate);
        }

        let drawing = drawing(&net, &learned, &posterior, &p);
        let svg = drawing
            .render_dag_svg()
            .map_err(figure_error("the network"))?;
        let summary = summary(&p, &data, &learned, &posterior, log_ml, color_isolated)?;
        let uses = uses_table(&aff, &data)?;

        ctx.output_json("network", &net)?;
        ctx.output(
            "bif",
            net.to_bif()
                .map_err(|e| StageError::new(format!("writing BIF: {e}")))?
                .into_bytes(),
        )?;
        ctx.output(
            "edges",
            edges_csv(data.variables(), &learned.dag, &posterior).into_bytes(),
        )?;
        ctx.output("dot", drawing.to_dot().into_bytes())?;
        ctx.output("svg", svg.into_bytes())?;
        let layout = drawing
            .layered_layout()
            .map_err(figure_error("the network"))?;
        let png = drawing
            .render_dag_png(layout.width.ceil() as u32, layout.height.ceil() as u32)
            .map_err(figure_error("the network"))?;
        ctx.output("png", png)?;
        ctx.output("summary", summary.into_bytes())?;
        ctx.output("uses_csv", uses.csv.into_bytes())?;
        ctx.output("uses_md", uses.markdown.into_bytes())
    }
}

/// Edge posteriors: MCMC's sample frequencies, or 1/0 for a fixed structure.
fn edge_posterior(learned: &Learned) -> Vec<Vec<f64>> {
    match &learned.mcmc {
        Some(r) => r.edge_posterior.clone(),
        None => {
            let n = learned.dag.n();
            (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| if learned.dag.has_arc(i, j) { 1.0 } else { 0.0 })
                        .collect()
                })
                .collect()
        }
    }
}

fn edges_csv(vars: &[Variable], dag: &Dag, posterior: &[Vec<f64>]) -> String {
    let mut t = Table::new(["from", "to", "posterior", "in_network"]);
    for (i, row) in posterior.iter().enumerate() {
        for (j, &p) in row.iter().enumerate() {
            if i != j {
                // Pushing four cells into a four-column table cannot fail.
                let _ = t.push_row([
                    vars[i].name.clone(),
                    vars[j].name.clone(),
                    format!("{p}"),
                    (dag.has_arc(i, j) as u8).to_string(),
                ]);
            }
        }
    }
    t.to_csv()
}

/// The group of a variable in the Fig. 4 drawing.
pub fn group_of(name: &str) -> &'static str {
    if name == ACTION {
        "action"
    } else if OBJECT_FEATURES.contains(&name) {
        "object features"
    } else if EFFECTS.contains(&name) {
        "effects"
    } else {
        "other"
    }
}

fn drawing(
    net: &Network,
    learned: &Learned,
    posterior: &[Vec<f64>],
    p: &LearnParams,
) -> GraphDrawing {
    let title = match (&p.structure, &learned.mcmc) {
        (StructureSpec::Mcmc, Some(_)) => format!(
            "Affordance network ({} graph of structure MCMC; arcs labelled with their posterior)",
            match p.mcmc.select {
                Select::Map => "MAP",
                Select::MostFrequent => "most frequent",
            }
        ),
        _ => format!("Affordance network ({})", p.structure.label()),
    };
    let mut g = GraphDrawing::new(title);
    // Actions first, then object features, then effects, as in Fig. 4.
    let vars = net.variables();
    for group in ["action", "object features", "effects", "other"] {
        for v in vars.iter().filter(|v| group_of(&v.name) == group) {
            g = g.node(v.name.clone(), v.name.clone(), group);
        }
    }
    for (i, j) in learned.dag.arcs() {
        let (label, weight) = if learned.mcmc.is_some() {
            (
                Some(figures::format_fixed(posterior[i][j], 2)),
                Some(posterior[i][j]),
            )
        } else {
            (None, None)
        };
        g = g.edge_with(vars[i].name.clone(), vars[j].name.clone(), label, weight);
    }
    g
}

fn arcs_text(dag: &Dag, vars: &[Variable]) -> String {
    let arcs = dag.to_named_arcs(vars);
    if arcs.is_empty() {
        return "(no arcs)".to_string();
    }
    arcs.iter()
        .map(|(a, b)| format!("{a} → {b}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn summary(
    p: &LearnParams,
    data: &Dataset,
    learned: &Learned,
    posterior: &[Vec<f64>],
    log_ml: f64,
    color_isolated: bool,
) -> Result<String, StageError> {
    let vars = data.variables();
    let score = p.mcmc.score;
    let score_name = match score {
        Score::Bdeu { ess } => format!("BDeu, ESS {ess}"),
        Score::K2 => "K2".to_string(),
        Score::Bic => "BIC".to_string(),
    };
    let prior_name = match p.prior {
        Prior::Bdeu { ess } => format!("BDeu, ESS {ess}"),
        Prior::K2 => "K2 (all pseudo-counts 1)".to_string(),
    };
    let sc = |dag: &Dag| {
        score
            .log_marginal_likelihood(dag, data)
            .map_err(|e| StageError::new(format!("scoring: {e}")))
    };
    let mut s = format!(
        "# Affordance network\n\n{} trials; structure: {}; parameters: Dirichlet posterior mean ({prior_name}).\n\n",
        data.n_rows(),
        p.structure.label()
    );
    s.push_str(&format!(
        "**Arcs** ({}): {}\n\n",
        learned.dag.n_arcs(),
        arcs_text(&learned.dag, vars)
    ));
    s.push_str(&format!(
        "**Color isolated:** {} (docs/modelling.md §1: in the real trials colour is tied to the objects; in the simulated world it has no effect by construction, so this checks the structure learner).\n\n",
        if color_isolated { "yes" } else { "no" }
    ));
    s.push_str(&format!("## Log marginal likelihood ({score_name}, natural log)\n\n| structure | ln p(D \\| G) | arcs |\n|---|---:|---:|\n"));
    s.push_str(&format!(
        "| this network | {} | {} |\n",
        figures::format_fixed(log_ml, 2),
        learned.dag.n_arcs()
    ));
    let reference: [(&str, bayesnet::Result<Dag>); 3] = [
        (
            "S1 (docs/modelling.md §1)",
            bayesnet::affordance::structure_s1(vars),
        ),
        (
            "S2 (docs/modelling.md §1)",
            bayesnet::affordance::structure_s2(vars),
        ),
        ("empty graph", Ok(Dag::empty(vars.len()))),
    ];
    for (name, dag) in reference {
        if let Ok(dag) = dag {
            s.push_str(&format!(
                "| {name} | {} | {} |\n",
                figures::format_fixed(sc(&dag)?, 2),
                dag.n_arcs()
            ));
        }
    }
    if let Some(r) = &learned.mcmc {
        s.push_str(&mcmc_section(p, vars, r, &score_name, &sc)?);
        s.push_str(&edge_posterior_section(vars, posterior));
    }
    Ok(s)
}

/// The structure MCMC: its settings and acceptance, MAP beside the most frequent graph.
fn mcmc_section(
    p: &LearnParams,
    vars: &[Variable],
    r: &McmcResult,
    score_name: &str,
    sc: &dyn Fn(&Dag) -> Result<f64, StageError>,
) -> Result<String, StageError> {
    let mut s = String::new();
    let share = r.most_frequent_count as f64 / r.samples.max(1) as f64;
    let same = r.map_dag == r.most_frequent_dag;
    let shd = r
        .map_dag
        .cpdag_shd(&r.most_frequent_dag)
        .map_err(|e| StageError::new(e.to_string()))?;
    s.push_str(&format!(
        "\n## Structure MCMC\n\n{} steps after {} burn-in, thinning {}, score {score_name}, root nodes {}. Acceptance rate {}; {} distinct graphs among {} samples.\n\n",
        p.mcmc.steps,
        p.mcmc.burn_in,
        p.mcmc.thin,
        if p.mcmc.constraints.root_nodes.is_empty() {
            "none".to_string()
        } else {
            p.mcmc.constraints.root_nodes.join(", ")
        },
        p3(r.acceptance_rate),
        r.distinct_dags,
        r.samples
    ));
    s.push_str(&format!(
        "| graph | ln p(D \\| G) | arcs | sampled |\n|---|---:|---:|---:|\n| MAP (highest score visited) | {} | {} | – |\n| most frequent | {} | {} | {} ({}) |\n\n",
        figures::format_fixed(r.map_score, 2),
        r.map_dag.n_arcs(),
        figures::format_fixed(sc(&r.most_frequent_dag)?, 2),
        r.most_frequent_dag.n_arcs(),
        r.most_frequent_count,
        p3(share)
    ));
    if same {
        s.push_str("MAP and most frequent graph are the same graph.\n\n");
    } else {
        s.push_str(&format!(
            "MAP and most frequent graph differ (CPDAG structural Hamming distance {shd}{}).\n\n- MAP: {}\n- most frequent: {}\n\n",
            if shd == 0 { ": Markov equivalent" } else { "" },
            arcs_text(&r.map_dag, vars),
            arcs_text(&r.most_frequent_dag, vars)
        ));
    }
    Ok(s)
}

/// The edge posteriors of the sampled graphs (≥ 0.05), and the largest one at Color.
fn edge_posterior_section(vars: &[Variable], posterior: &[Vec<f64>]) -> String {
    let mut s = String::new();
    s.push_str("### Edge posteriors ≥ 0.05\n\n| arc | posterior |\n|---|---:|\n");
    let mut arcs: Vec<(usize, usize, f64)> = Vec::new();
    for (i, row) in posterior.iter().enumerate() {
        for (j, &q) in row.iter().enumerate() {
            if i != j && q >= 0.05 {
                arcs.push((i, j, q));
            }
        }
    }
    arcs.sort_by(|a, b| b.2.total_cmp(&a.2).then((a.0, a.1).cmp(&(b.0, b.1))));
    for (i, j, q) in arcs {
        s.push_str(&format!(
            "| {} → {} | {} |\n",
            vars[i].name,
            vars[j].name,
            p3(q)
        ));
    }
    let color = vars.iter().position(|v| v.name == "Color");
    if let Some(c) = color {
        let max_color = (0..vars.len())
            .filter(|&v| v != c)
            .map(|v| posterior[c][v].max(posterior[v][c]))
            .fold(0.0, f64::max);
        s.push_str(&format!(
            "\nLargest posterior of any arc at Color: {}.\n",
            p3(max_color)
        ));
    }
    s
}

/// The Fig. 2 table in both forms.
pub struct UsesTable {
    pub csv: String,
    pub markdown: String,
}

/// The three uses of the network at one object (shape, size) and action.
struct Uses {
    object: (usize, usize),
    action: usize,
    /// Trials of the action on the object.
    trials: usize,
    /// Effect prediction: P(E | O, A) per effect variable, and the most likely tuple E*.
    marginals: Vec<Vec<f64>>,
    tuple: [usize; 4],
    p_tuple: f64,
    /// Action recognition P(A | O, E*) and its argmax.
    recognition: Vec<f64>,
    recognised: usize,
    /// Object selection P(O | A, E*) over `objects` and its argmax.
    selection: Vec<f64>,
    selected: usize,
}

impl Uses {
    fn infer(
        aff: &Affordances<'_>,
        data: &Dataset,
        (sh, sz): (usize, usize),
        a: usize,
    ) -> Result<Self, StageError> {
        let [_, shape, size] = aff.features;
        let action = aff.action;
        let trials = (0..data.n_rows())
            .filter(|&r| {
                data.value(r, action) == a
                    && data.value(r, shape) == sh
                    && data.value(r, size) == sz
            })
            .count();
        let ev = [(action, a), (shape, sh), (size, sz)];
        let marginals = aff
            .effects
            .iter()
            .map(|&e| aff.marginal(&ev, e))
            .collect::<Result<Vec<_>, _>>()?;
        let joint = aff.effect_joint(&ev)?;
        let best = argmax(&joint);
        let tuple = aff.effect_tuple(best);
        let recognition = aff.action_posterior(&tuple, Some([None, Some(sh), Some(sz)]))?;
        let mut ev_sel: Vec<(usize, usize)> = vec![(action, a)];
        ev_sel.extend(aff.effects.iter().copied().zip(tuple));
        let selection = aff.joint(&ev_sel, &[shape, size])?;
        Ok(Uses {
            object: (sh, sz),
            action: a,
            trials,
            marginals,
            tuple,
            p_tuple: joint[best],
            recognised: argmax(&recognition),
            recognition,
            selected: argmax(&selection),
            selection,
        })
    }
}

/// The CSV and the three Markdown tables of the uses, a row per object and action.
struct UsesTables<'a> {
    aff: &'a Affordances<'a>,
    /// Every (shape, size), in the order of the object-selection columns.
    objects: Vec<(usize, usize)>,
    csv: Table,
    prediction: Table,
    recognition: Table,
    selection: Table,
}

fn uses_table_error(e: figures::FigureError) -> StageError {
    StageError::new(format!("uses table: {e}"))
}

impl<'a> UsesTables<'a> {
    fn new(aff: &'a Affordances<'a>) -> Self {
        let [_, shape, size] = aff.features;
        let mut objects = Vec::new();
        for sh in 0..aff.card(shape) {
            for sz in 0..aff.card(size) {
                objects.push((sh, sz));
            }
        }
        let mut header: Vec<String> = vec![
            "shape".into(),
            "size".into(),
            "action".into(),
            "trials".into(),
        ];
        for &e in &aff.effects {
            for st in aff.states(e) {
                header.push(format!("P({}={st}|O,A)", aff.net.variables()[e].name));
            }
        }
        header.push("most_likely_effects".into());
        header.push("P(E*|O,A)".into());
        for st in aff.states(aff.action) {
            header.push(format!("P(A={st}|O,E*)"));
        }
        header.push("recognised".into());
        for &(sh, sz) in &objects {
            header.push(format!(
                "P(O={}/{}|A,E*)",
                aff.states(shape)[sh],
                aff.states(size)[sz]
            ));
        }
        header.push("selected_object".into());
        UsesTables {
            aff,
            objects,
            csv: Table::new(header),
            prediction: Table::new([
                "object",
                "action",
                "trials",
                "ObjVel",
                "ObjHandVel",
                "HandVel",
                "Contact",
                "most likely E*",
                "P(E* | O, A)",
            ]),
            recognition: Table::new(["object", "E*", "P(A | O, E*)", "recognised"]),
            selection: Table::new([
                "action",
                "E*",
                "most likely objects P(O | A, E*)",
                "selected",
            ]),
        }
    }

    fn object_name(&self, (sh, sz): (usize, usize)) -> String {
        let [_, shape, size] = self.aff.features;
        format!(
            "{} {}",
            self.aff.states(size)[sz],
            self.aff.states(shape)[sh]
        )
    }

    /// "state p, ..." of variable `v`'s distribution `p`.
    fn dist(&self, v: usize, p: &[f64]) -> String {
        self.aff
            .states(v)
            .iter()
            .zip(p)
            .map(|(s, q)| format!("{s} {}", figures::format_fixed(*q, 2)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn push(&mut self, u: &Uses) -> Result<(), StageError> {
        let aff = self.aff;
        let [_, shape, size] = aff.features;
        let action_name = aff.states(aff.action)[u.action].clone();
        let recognised = aff.states(aff.action)[u.recognised].clone();
        let object = self.object_name(u.object);
        let selected = self.object_name(self.objects[u.selected]);
        let tuple_text = aff.describe_effects(&u.tuple);
        let mut row: Vec<String> = vec![
            aff.states(shape)[u.object.0].clone(),
            aff.states(size)[u.object.1].clone(),
            action_name.clone(),
            u.trials.to_string(),
        ];
        row.extend(u.marginals.iter().flatten().map(|q| p3(*q)));
        row.extend([tuple_text.clone(), p3(u.p_tuple)]);
        row.extend(u.recognition.iter().map(|q| p3(*q)));
        row.push(recognised.clone());
        row.extend(u.selection.iter().map(|q| p3(*q)));
        row.push(selected.clone());
        self.csv.push_row(row).map_err(uses_table_error)?;

        let mut md = vec![object.clone(), action_name.clone(), u.trials.to_string()];
        md.extend(
            aff.effects
                .iter()
                .zip(&u.marginals)
                .map(|(&e, m)| self.dist(e, m)),
        );
        md.extend([tuple_text.clone(), p3(u.p_tuple)]);
        self.prediction.push_row(md).map_err(uses_table_error)?;
        self.recognition
            .push_row([
                object.clone(),
                format!("{tuple_text} (from {action_name})"),
                self.dist(aff.action, &u.recognition),
                recognised,
            ])
            .map_err(uses_table_error)?;
        let mut ranked: Vec<usize> = (0..u.selection.len()).collect();
        ranked.sort_by(|&x, &y| u.selection[y].total_cmp(&u.selection[x]).then(x.cmp(&y)));
        let top: Vec<String> = ranked
            .iter()
            .take(3)
            .map(|&k| {
                let p = figures::format_fixed(u.selection[k], 2);
                format!("{} {p}", self.object_name(self.objects[k]))
            })
            .collect();
        self.selection
            .push_row([
                action_name,
                format!("{tuple_text} (from {object})"),
                top.join(", "),
                selected,
            ])
            .map_err(uses_table_error)
    }
}

/// For every object (Shape × Size) and action: effect prediction P(E | O, A) (marginals and
/// the most likely effect tuple), action recognition P(A | O, E*) and object selection
/// P(O | A, E*) for that most likely tuple E*.
pub fn uses_table(aff: &Affordances<'_>, data: &Dataset) -> Result<UsesTable, StageError> {
    let mut tables = UsesTables::new(aff);
    for object in tables.objects.clone() {
        for a in 0..aff.card(aff.action) {
            tables.push(&Uses::infer(aff, data, object, a)?)?;
        }
    }
    let markdown = format!(
        "# The three uses of the affordance network (paper Fig. 2)\n\nObjects are (shape, size) pairs; colour is marginalised. E* is the most likely effect tuple of the object and action. Junction-tree inference on the learned network.\n\n## Effect prediction P(E | O, A)\n\n{}\n## Action recognition P(A | O, E*)\n\n{}\n## Object selection P(O | A, E*)\n\n{}",
        tables.prediction.to_markdown(),
        tables.recognition.to_markdown(),
        tables.selection.to_markdown()
    );
    Ok(UsesTable {
        csv: tables.csv.to_csv(),
        markdown,
    })
}

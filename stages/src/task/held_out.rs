//! `held_out`: the demonstration's incompleteness made harder, and what the affordance model
//! contributes to it. `undemonstrated` leaves out one state at a time; this stage leaves out
//! `k` states at once for every `k` of `sizes` (every subset of that size when there are at
//! most `subsets` of them, else `subsets` drawn at random), learns by BIRL from the rest at
//! `seeds` derived seeds, and counts how often the learned greedy action is optimal in the
//! left-out states and in the demonstrated ones. It does so twice: on the model extracted
//! from the affordance network (the `tensor` input) and on the ablation model with no
//! knowledge of the objects (`taskmodel::uniform_outcome_model`: every action on an object
//! removes it, leaves it or ends the task with probability 1/3), so the two columns side by
//! side show what the affordances contribute where no one demonstrated.

use engine::ParamError;
use engine::base::seed::derive;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Table};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use taskmodel::{ActionSets, Task, uniform_outcome_model};

use super::common::{
    BirlSettings, DEMONSTRATION_INPUTS, LearningInputs, birl_params, default_demonstration,
    default_tie_tol, learn_all, mdp_of, own_and_derived_seeds,
};
use crate::interval::{count_with_interval, wilson};
use crate::outputs::{output_tables, table_outputs};

pub struct HeldOut;

birl_params! {
    pub struct HeldOutParams {
        ..BirlSettings,
        /// How many states are left out at once, one row each (0: the whole demonstration).
        #[serde(default = "default_sizes")]
        pub sizes: Vec<usize>,
        /// Subsets per size: every subset when there are at most this many, else this many
        /// distinct ones drawn at random from the stage's seed.
        #[serde(default = "default_subsets")]
        pub subsets: usize,
        /// Derived BIRL seeds per subset.
        #[serde(default = "default_seeds")]
        pub seeds: usize,
        #[serde(default = "default_tie_tol")]
        pub tie_tol: f64,
        /// The demonstration states are left out of (default Demo1, the error-free one).
        #[serde(default = "default_demonstration")]
        pub demonstration: String,
    }
}

fn default_sizes() -> Vec<usize> {
    vec![0, 1, 2, 3, 5]
}
fn default_subsets() -> usize {
    15
}
fn default_seeds() -> usize {
    3
}

/// The two transition models the stage learns on.
const MODELS: [(&str, &str); 2] = [
    ("affordances", "model extracted from the affordance network"),
    ("uniform", "no knowledge of the objects (1/3 per outcome)"),
];

/// One size on one model: counts over every (subset, seed) run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SizeResult {
    /// `affordances` or `uniform`.
    pub model: String,
    /// States left out at once.
    pub size: usize,
    pub subsets: usize,
    /// BIRL runs: subsets × seeds.
    pub runs: usize,
    /// Left-out states (summed over runs) where the greedy action is optimal, of how many.
    pub left_out_optimal: usize,
    pub left_out_scored: usize,
    /// Runs in which every left-out state is optimal.
    pub runs_all_left_out_optimal: usize,
    /// Runs in which every demonstrated (kept) state is optimal.
    pub runs_rest_optimal: usize,
    /// The left-out state optimal least often (its optimal count and runs), if any.
    pub hardest: Option<(String, usize, usize)>,
}

/// `held_out`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOutSummary {
    pub demonstration: String,
    pub settings: BirlSettings,
    pub seeds: usize,
    pub results: Vec<SizeResult>,
}

impl Stage for HeldOut {
    type Params = HeldOutParams;
    const NAME: &'static str = "held_out";
    const VERSION: u32 = 1;
    const DOC: &'static str = "several demonstrated states left out at once, learned on the extracted model and on a model with no knowledge of the objects: how often the left-out and the other states are optimal";
    const INPUTS: &'static [InputSpec] = &DEMONSTRATION_INPUTS;
    const OUTPUTS: &'static [OutputSpec] = &table_outputs(
        (
            "held_out.md",
            "per model and number of states left out: left-out and other states optimal, with 95 % intervals",
        ),
        ("held_out.csv", "the same, one row per model and size"),
        ("held_out.json", "the same as JSON"),
    );

    fn validate(&self, p: &HeldOutParams) -> Vec<ParamError> {
        let runs = (p.sizes.len() * p.subsets * p.seeds * MODELS.len()) as u64;
        p.birl().validate(runs, Some("seeds"))
    }

    fn run(&self, p: HeldOutParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let pairs = inputs.demonstration_pairs(&p.demonstration)?;
        let truth = inputs.demos.optimal_sets();
        let mut states: Vec<usize> = pairs.iter().map(|&(x, _)| x).collect();
        states.sort_unstable();
        states.dedup();
        if let Some(&k) = p.sizes.iter().find(|&&k| k > states.len()) {
            return Err(StageError::new(format!(
                "param `sizes`: {k} states cannot be left out of {}'s {}",
                p.demonstration,
                states.len()
            )));
        }
        let seeds = own_and_derived_seeds(ctx.seed(), p.seeds)[1..].to_vec();
        let uniform = uniform_outcome_model(&inputs.task);
        let mdps = [inputs.mdp(&settings)?, mdp_of(&uniform, settings.gamma)?];
        let mut results = Vec::new();
        for (mdp, (model, _)) in mdps.iter().zip(MODELS) {
            for &k in &p.sizes {
                let subsets = subsets_of(
                    &states,
                    k,
                    p.subsets,
                    derive(ctx.seed(), &format!("subsets of {k}")),
                );
                let mut tally = Tally::new(model, k, subsets.len());
                for left in &subsets {
                    let kept: Vec<(usize, usize)> = pairs
                        .iter()
                        .copied()
                        .filter(|(x, _)| !left.contains(x))
                        .collect();
                    for l in learn_all(ctx, mdp, &kept, &settings, p.tie_tol, &seeds)? {
                        tally.add(&truth, left, &l.policy);
                    }
                }
                let result = tally.finish(&inputs.task);
                ctx.metric(
                    &format!("{model}.left_out_{k}.optimal_share"),
                    share(result.left_out_optimal, result.left_out_scored),
                );
                results.push(result);
            }
        }
        let summary = HeldOutSummary {
            demonstration: p.demonstration.clone(),
            settings,
            seeds: seeds.len(),
            results,
        };
        let (md, csv) =
            render(&summary).map_err(|e| StageError::new(format!("held-out states: {e}")))?;
        output_tables(ctx, md, csv, &summary)
    }
}

fn share(k: usize, n: usize) -> f64 {
    if n == 0 { 1.0 } else { k as f64 / n as f64 }
}

/// The subsets of `states` of size `k`: all of them when there are at most `limit`, in
/// lexicographic order; else `limit` distinct ones drawn from `seed` (each sorted), in the
/// order drawn. None when `k` exceeds the states.
pub fn subsets_of(states: &[usize], k: usize, limit: usize, seed: u64) -> Vec<Vec<usize>> {
    if k > states.len() {
        return Vec::new();
    }
    if count_at_most(states.len(), k, limit) {
        let mut all = Vec::new();
        combinations(states, k, &mut Vec::new(), &mut all);
        return all;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut drawn: Vec<Vec<usize>> = Vec::with_capacity(limit);
    let mut pool = states.to_vec();
    while drawn.len() < limit {
        pool.shuffle(&mut rng);
        let mut s = pool[..k].to_vec();
        s.sort_unstable();
        if !drawn.contains(&s) {
            drawn.push(s);
        }
    }
    drawn
}

/// Whether C(n, k) ≤ limit, without overflow.
fn count_at_most(n: usize, k: usize, limit: usize) -> bool {
    let k = k.min(n - k);
    let mut c: u128 = 1;
    for i in 0..k {
        c = c * (n - i) as u128 / (i + 1) as u128;
        if c > limit as u128 {
            return false;
        }
    }
    true
}

fn combinations(rest: &[usize], k: usize, prefix: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
    if k == 0 {
        out.push(prefix.clone());
        return;
    }
    for i in 0..rest.len() {
        if rest.len() - i < k {
            break;
        }
        prefix.push(rest[i]);
        combinations(&rest[i + 1..], k - 1, prefix, out);
        prefix.pop();
    }
}

/// Counts of one model and size while its runs come in.
struct Tally {
    result: SizeResult,
    /// Per state: (runs optimal while left out, runs left out).
    per_state: std::collections::BTreeMap<usize, (usize, usize)>,
}

impl Tally {
    fn new(model: &str, size: usize, subsets: usize) -> Self {
        Tally {
            result: SizeResult {
                model: model.to_string(),
                size,
                subsets,
                runs: 0,
                left_out_optimal: 0,
                left_out_scored: 0,
                runs_all_left_out_optimal: 0,
                runs_rest_optimal: 0,
                hardest: None,
            },
            per_state: Default::default(),
        }
    }

    fn add(&mut self, truth: &ActionSets, left: &[usize], policy: &[usize]) {
        let r = &mut self.result;
        r.runs += 1;
        let mut all_left = true;
        for &x in left {
            let ok = truth.contains(x, policy[x]);
            r.left_out_scored += 1;
            r.left_out_optimal += usize::from(ok);
            all_left &= ok;
            let e = self.per_state.entry(x).or_default();
            e.0 += usize::from(ok);
            e.1 += 1;
        }
        r.runs_all_left_out_optimal += usize::from(all_left);
        let rest = truth
            .sets
            .iter()
            .enumerate()
            .filter(|(y, s)| s.is_some() && !left.contains(y))
            .all(|(y, _)| truth.contains(y, policy[y]));
        r.runs_rest_optimal += usize::from(rest);
    }

    fn finish(mut self, task: &Task) -> SizeResult {
        // The lowest share; the first state in index order on a tie.
        self.result.hardest = self
            .per_state
            .iter()
            .min_by(|a, b| {
                let (sa, sb) = (share(a.1.0, a.1.1), share(b.1.0, b.1.1));
                sa.total_cmp(&sb).then(a.0.cmp(b.0))
            })
            .map(|(&x, &(ok, n))| (task.state_name(x), ok, n));
        self.result
    }
}

fn percent_interval(k: usize, n: usize) -> String {
    match wilson(k, n) {
        Some(i) => format!(
            "{k}/{n} ({:.0} %, {})",
            100.0 * i.estimate,
            i.brackets(100.0, 0)
        ),
        None => "–".to_string(),
    }
}

/// One row per size, the two models side by side; the CSV has one row per model and size.
fn tables(s: &HeldOutSummary) -> Result<(Table, String), figures::FigureError> {
    let mut md = Table::new([
        "states left out",
        "subsets × seeds",
        "left-out states optimal: affordances",
        "no affordances (uniform)",
        "other states all optimal: affordances",
        "no affordances (uniform)",
        "hardest left-out state: affordances",
        "no affordances (uniform)",
    ])
    .with_align(&[
        Align::Right,
        Align::Right,
        Align::Left,
        Align::Left,
        Align::Left,
        Align::Left,
        Align::Left,
        Align::Left,
    ])?;
    let mut csv = Table::new([
        "model",
        "size",
        "subsets",
        "runs",
        "left_out_optimal",
        "left_out_scored",
        "runs_all_left_out_optimal",
        "runs_rest_optimal",
        "hardest",
        "hardest_optimal",
        "hardest_runs",
    ]);
    let hardest = |r: &SizeResult| match &r.hardest {
        Some((name, ok, n)) => format!("{name} ({ok}/{n})"),
        None => "–".to_string(),
    };
    let with = s.results.iter().filter(|r| r.model == MODELS[0].0);
    for a in with {
        let Some(u) = s
            .results
            .iter()
            .find(|r| r.model == MODELS[1].0 && r.size == a.size)
        else {
            continue;
        };
        md.push_row([
            a.size.to_string(),
            format!("{} × {}", a.subsets, s.seeds),
            percent_interval(a.left_out_optimal, a.left_out_scored),
            percent_interval(u.left_out_optimal, u.left_out_scored),
            count_with_interval(a.runs_rest_optimal, a.runs),
            count_with_interval(u.runs_rest_optimal, u.runs),
            hardest(a),
            hardest(u),
        ])?;
    }
    for r in &s.results {
        let (name, ok, n) = r.hardest.clone().unwrap_or_default();
        csv.push_row([
            r.model.clone(),
            r.size.to_string(),
            r.subsets.to_string(),
            r.runs.to_string(),
            r.left_out_optimal.to_string(),
            r.left_out_scored.to_string(),
            r.runs_all_left_out_optimal.to_string(),
            r.runs_rest_optimal.to_string(),
            name,
            ok.to_string(),
            n.to_string(),
        ])?;
    }
    Ok((md, csv.to_csv()))
}

fn render(s: &HeldOutSummary) -> Result<(String, String), figures::FigureError> {
    let (md, csv) = tables(s)?;
    let mut text = format!(
        "# States left out of the demonstration, with and without the affordances\n\n\
         Several states of {demo} are left out at once (all their pairs removed, the rest \
         kept) and BIRL learns from the rest at {seeds} derived seeds (η {eta}, {steps} \
         steps{refined}), on two transition models: the one extracted from the affordance \
         network, and one with no knowledge of the objects (every action on an object removes \
         it, leaves it or ends the task with probability 1/3 each). \"Optimal\" is the learned \
         greedy action lying in {demo}'s set; counts with 95 % Wilson intervals.\n\n",
        demo = s.demonstration,
        seeds = s.seeds,
        eta = s.settings.eta,
        steps = s.settings.steps,
        refined = if s.settings.refine_map {
            ", refined MAP"
        } else {
            ""
        },
    );
    text.push_str(&md.to_markdown());
    text.push_str(
        "\nOn the model without affordances the three primitives acting on a slot have the \
         same transition rows, hence the same Q-values: the greedy action there is the first \
         listed (a touch), optimal only where a touch is, in demonstrated states as in \
         left-out ones.\n",
    );
    Ok((text, csv))
}

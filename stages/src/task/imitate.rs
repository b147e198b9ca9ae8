//! `imitate`: the end-to-end experiment. The state–action pairs the robot recognised from
//! the simulated demonstrator seen from outside (`record_demonstrations`, or a user's
//! recordings through `import_demonstrations`) are all it learns from: BIRL on the extracted
//! model gives the policy, shown beside what was demonstrated, what was recognised (errors
//! marked) and the optimal (ground-truth) sets it is scored against.

use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Table, format_fixed};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::common::{
    BirlSettings, action_list, check_gamma, default_delta, default_eta, default_gamma,
    default_rmax, default_steps, default_tie_tol, learn_shared, mdp_of, repetition_seed,
    shared_demos, shared_task, shared_tensor,
};
use crate::pairs::StateActionPairs;

pub struct Imitate;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImitateParams {
    #[serde(default = "default_eta")]
    pub eta: f64,
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    #[serde(default = "default_rmax")]
    pub rmax: f64,
    #[serde(default = "default_delta")]
    pub delta: f64,
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// Refine the MAP reward by coordinate ascent (irl's `refine_map`).
    #[serde(default)]
    pub refine_map: bool,
    /// Derived seeds over which the learned policy is scored again.
    #[serde(default = "default_seeds")]
    pub seeds: usize,
    #[serde(default = "default_tie_tol")]
    pub tie_tol: f64,
}

fn default_seeds() -> usize {
    20
}

/// `imitate`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImitateSummary {
    pub task: String,
    pub settings: BirlSettings,
    pub seed: u64,
    pub pairs: usize,
    /// Pairs whose recognised action differs from the demonstrated one (when known).
    pub recognition_errors: usize,
    /// Pairs with a known demonstrated action.
    pub pairs_with_truth: usize,
    /// States with at least one pair.
    pub states_demonstrated: usize,
    /// Learned greedy action names per state.
    pub policy: Vec<String>,
    pub ties: Vec<Vec<String>>,
    /// States with a ground-truth set, and those whose greedy action is in it.
    pub scored: usize,
    pub correct: usize,
    /// `state: action` outside the ground-truth set.
    pub wrong: Vec<String>,
    pub seeds: usize,
    /// Derived seeds at which the policy is optimal in every scored state.
    pub seeds_all_correct: usize,
    /// Mean number of correct states over the derived seeds.
    pub mean_correct: f64,
}

impl Stage for Imitate {
    type Params = ImitateParams;
    const NAME: &'static str = "imitate";
    const VERSION: u32 = 1;
    const DOC: &'static str = "end to end: pairs recognised from the simulated demonstrator -> BIRL -> policy, recognition errors shown, scored against the optimal sets";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one(
            "pairs",
            "recognised state-action pairs (record_demonstrations.pairs, stages::pairs JSON)",
        ),
        super::common::TENSOR_INPUT,
        super::common::TASK_INPUT,
        InputSpec::one(
            "demos",
            "demonstration table: its ground-truth column scores the learned policy",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::published(
            "markdown",
            "imitate.md",
            "per state: demonstrated, recognised (errors marked), learned, optimal set",
        ),
        OutputSpec::published("csv", "imitate.csv", "the same table as CSV"),
        OutputSpec::published(
            "summary",
            "imitate.json",
            "counts, the learned policy and its score over derived seeds",
        ),
    ];

    fn validate(&self, p: &ImitateParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::birl(
            &mut e,
            &BirlSettings {
                eta: p.eta,
                gamma: p.gamma,
                rmax: p.rmax,
                delta: p.delta,
                steps: p.steps,
                refine_map: p.refine_map,
            },
            p.seeds as u64,
            Some("seeds"),
        );
        e
    }

    fn run(&self, p: ImitateParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        check_gamma(p.gamma)?;
        let task = shared_task(ctx, "task")?;
        let demos = shared_demos(ctx, "demos", "task")?;
        let tensor = shared_tensor(ctx, "tensor", "task")?;
        let (named, indexed) = StateActionPairs::load(ctx.input_text("pairs")?, &task)
            .map_err(|e| ctx.input_error("pairs", e))?;
        if indexed.is_empty() {
            return Err(ctx.input_error("pairs", "no state-action pairs to learn from"));
        }
        let mdp = mdp_of(&tensor, p.gamma)?;
        let settings = BirlSettings {
            eta: p.eta,
            gamma: p.gamma,
            rmax: p.rmax,
            delta: p.delta,
            steps: p.steps,
            refine_map: p.refine_map,
        };
        let pairs: Vec<(usize, usize)> = indexed.iter().map(|q| (q.state, q.action)).collect();
        let truth = demos.optimal_sets();
        let score = |policy: &[usize]| {
            truth
                .score(policy)
                .map_err(|e| StageError::new(format!("scoring: {e}")))
        };
        let mut rng = ChaCha8Rng::seed_from_u64(ctx.seed());
        let learned = learn_shared(ctx, &mdp, &pairs, &settings, p.tie_tol, &mut rng)?;
        let own = score(&learned.policy)?;
        let mut all_correct = 0;
        let mut correct_sum = 0usize;
        for i in 0..p.seeds {
            let mut rng = ChaCha8Rng::seed_from_u64(repetition_seed(ctx.seed(), i));
            let l = learn_shared(ctx, &mdp, &pairs, &settings, p.tie_tol, &mut rng)?;
            let s = score(&l.policy)?;
            correct_sum += s.correct;
            all_correct += usize::from(s.correct == s.total);
        }
        let names = |a: usize| task.actions()[a].name.clone();
        let mut demonstrated_states: Vec<usize> = indexed.iter().map(|q| q.state).collect();
        demonstrated_states.sort_unstable();
        demonstrated_states.dedup();
        let summary = ImitateSummary {
            task: task.name().to_string(),
            settings,
            seed: ctx.seed(),
            pairs: pairs.len(),
            recognition_errors: named.recognition_errors(),
            pairs_with_truth: indexed.iter().filter(|q| q.demonstrated.is_some()).count(),
            states_demonstrated: demonstrated_states.len(),
            policy: learned.policy.iter().map(|&a| names(a)).collect(),
            ties: learned
                .ties
                .iter()
                .map(|t| t.iter().map(|&a| names(a)).collect())
                .collect(),
            scored: own.total,
            correct: own.correct,
            wrong: own
                .wrong_states
                .iter()
                .map(|&x| format!("{}: {}", task.state_name(x), names(learned.policy[x])))
                .collect(),
            seeds: p.seeds,
            seeds_all_correct: all_correct,
            mean_correct: if p.seeds == 0 {
                0.0
            } else {
                correct_sum as f64 / p.seeds as f64
            },
        };
        ctx.metric("correct", summary.correct as f64);
        ctx.metric("recognition_errors", summary.recognition_errors as f64);
        ctx.metric("seeds_all_correct", all_correct as f64);

        // The per-state table.
        let fig = |e: figures::FigureError| StageError::new(format!("imitation table: {e}"));
        let truth_name = demos.columns[demos.ground_truth].name.clone();
        let mut md = Table::new([
            "state",
            "demonstrated",
            "recognised",
            "learned (ours)",
            &format!("optimal ({truth_name})"),
            "ok",
        ])
        .with_align(&[Align::Left; 6])
        .map_err(fig)?;
        let mut csv = Table::new([
            "state",
            "demonstrated",
            "recognised",
            "recognition_errors",
            "learned",
            "learned_ties",
            "optimal",
            "ok",
        ]);
        for x in 0..task.num_states() {
            let here: Vec<_> = indexed.iter().filter(|q| q.state == x).collect();
            let set = truth.sets[x].as_ref();
            if here.is_empty() && set.is_none() {
                continue;
            }
            let demonstrated: Vec<String> = here
                .iter()
                .map(|q| q.demonstrated.map(names).unwrap_or_else(|| "?".into()))
                .collect();
            let recognised: Vec<String> = here
                .iter()
                .map(|q| match q.demonstrated {
                    Some(d) if d != q.action => format!("{} ✗", names(q.action)),
                    _ => names(q.action),
                })
                .collect();
            let errors = here
                .iter()
                .filter(|q| q.demonstrated.is_some_and(|d| d != q.action))
                .count();
            let greedy = names(learned.policy[x]);
            let ties = &summary.ties[x];
            let shown = ties
                .iter()
                .map(|a| {
                    if *a == greedy {
                        format!("**{a}**")
                    } else {
                        a.clone()
                    }
                })
                .collect::<Vec<_>>()
                .join(", ");
            let ok = set.map(|s| s.contains(&learned.policy[x]));
            let join = |v: &[String]| {
                if v.is_empty() {
                    "–".to_string()
                } else {
                    v.join(", ")
                }
            };
            md.push_row([
                task.state_name(x),
                join(&demonstrated),
                join(&recognised),
                shown,
                set.map(|s| action_list(&task, s))
                    .unwrap_or_else(|| "–".into()),
                match ok {
                    Some(true) => "✓".into(),
                    Some(false) => "✗".into(),
                    None => "".into(),
                },
            ])
            .map_err(fig)?;
            csv.push_row([
                task.state_name(x),
                demonstrated.join(" "),
                here.iter()
                    .map(|q| names(q.action))
                    .collect::<Vec<_>>()
                    .join(" "),
                errors.to_string(),
                greedy.clone(),
                ties.join(" "),
                set.map(|s| action_list(&task, s).replace(", ", " "))
                    .unwrap_or_default(),
                ok.map(|b| b.to_string()).unwrap_or_default(),
            ])
            .map_err(fig)?;
        }
        let st = &settings;
        let mut text = format!(
            "# End to end: imitation from recognised demonstrations\n\n\
             {} state–action pairs over {} states, recognised by the affordance network from \
             the demonstrator seen from outside; {} of {} pairs with a known demonstrated \
             action were recognised wrong ({} %, marked ✗). BIRL on the extracted model (eta \
             {}, gamma {}, rewards in [-{r}, {r}] step {}, {} steps{}, seed {}).\n\n",
            summary.pairs,
            summary.states_demonstrated,
            summary.recognition_errors,
            summary.pairs_with_truth,
            format_fixed(
                100.0 * summary.recognition_errors as f64 / summary.pairs_with_truth.max(1) as f64,
                1
            ),
            st.eta,
            st.gamma,
            st.delta,
            st.steps,
            if st.refine_map { ", refined MAP" } else { "" },
            summary.seed,
            r = st.rmax,
        );
        text.push_str(&md.to_markdown());
        text.push_str(&format!(
            "\nLearned policy optimal (greedy action in the {truth_name} set) in **{}/{}** \
             states{}. Over {} derived seeds: optimal in every state at {} seeds, {} correct \
             states on average.\n",
            summary.correct,
            summary.scored,
            if summary.wrong.is_empty() {
                String::new()
            } else {
                format!(" (wrong: {})", summary.wrong.join("; "))
            },
            summary.seeds,
            summary.seeds_all_correct,
            format_fixed(summary.mean_correct, 2),
        ));
        ctx.output("markdown", text.into_bytes())?;
        ctx.output("csv", csv.to_csv().into_bytes())?;
        ctx.output_json("summary", &summary)
    }
}

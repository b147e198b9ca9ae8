//! `imitate`: the end-to-end experiment. The state–action pairs the robot recognised from
//! the simulated demonstrator seen from outside (`record_demonstrations`, or a user's
//! recordings through `import_demonstrations`) are all it learns from: BIRL on the extracted
//! model gives the policy, shown beside what was demonstrated, what was recognised (errors
//! marked) and the optimal (ground-truth) sets it is scored against.

use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Table, format_fixed};
use serde::{Deserialize, Serialize};
use taskmodel::{ActionSets, Task};

use super::common::{
    BirlSettings, Learned, LearningInputs, action_list, action_names, birl_params, default_tie_tol,
    learn_all, own_and_derived_seeds, ties_with_greedy,
};
use crate::outputs::{joined, output_tables, table_outputs};
use crate::pairs::{IndexedPair, StateActionPairs};

pub struct Imitate;

birl_params! {
    pub struct ImitateParams {
        ..BirlSettings,
        /// Derived seeds over which the learned policy is scored again.
        #[serde(default = "default_seeds")]
        pub seeds: usize,
        #[serde(default = "default_tie_tol")]
        pub tie_tol: f64,
    }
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
    const INPUTS: &'static [InputSpec] = &joined::<_, 4>(&[
        &[InputSpec::one(
            "pairs",
            "recognised state-action pairs (record_demonstrations.pairs, stages::pairs JSON)",
        )],
        &LearningInputs::specs(
            "demonstration table: its ground-truth column scores the learned policy",
        ),
    ]);
    const OUTPUTS: &'static [OutputSpec] = &table_outputs(
        (
            "imitate.md",
            "per state: demonstrated, recognised (errors marked), learned, optimal set",
        ),
        ("imitate.csv", "the same table as CSV"),
        (
            "imitate.json",
            "counts, the learned policy and its score over derived seeds",
        ),
    );

    fn validate(&self, p: &ImitateParams) -> Vec<ParamError> {
        p.birl().validate(p.seeds as u64, Some("seeds"))
    }

    fn run(&self, p: ImitateParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let task = &inputs.task;
        let (named, indexed) = StateActionPairs::load(ctx.input_text("pairs")?, task)
            .map_err(|e| ctx.input_error("pairs", e))?;
        if indexed.is_empty() {
            return Err(ctx.input_error("pairs", "no state-action pairs to learn from"));
        }
        let mdp = inputs.mdp(&settings)?;
        let pairs: Vec<(usize, usize)> = indexed.iter().map(|q| (q.state, q.action)).collect();
        let seeds = own_and_derived_seeds(ctx.seed(), p.seeds);
        let learned = learn_all(ctx, &mdp, &pairs, &settings, p.tie_tol, &seeds)?;
        let imitation = Imitation {
            task,
            indexed: &indexed,
            recognition_errors: named.recognition_errors(),
            truth: inputs.demos.optimal_sets(),
            truth_name: inputs.demos.columns[inputs.demos.ground_truth].name.clone(),
        };
        let summary = imitation.summary(&learned[0], &learned[1..], settings, ctx.seed())?;
        ctx.metric("correct", summary.correct as f64);
        ctx.metric("recognition_errors", summary.recognition_errors as f64);
        ctx.metric("seeds_all_correct", summary.seeds_all_correct as f64);
        let (md, csv) = imitation.tables(&learned[0], &summary)?;
        output_tables(ctx, imitation.markdown(&summary, &md), csv, &summary)
    }
}

/// What the policy is learned from and scored against.
struct Imitation<'a> {
    task: &'a Task,
    /// The recognised pairs, and how many of them differ from the demonstrated action.
    indexed: &'a [IndexedPair],
    recognition_errors: usize,
    /// The demonstration table's ground-truth sets, and the name of their column.
    truth: ActionSets,
    truth_name: String,
}

impl Imitation<'_> {
    fn score(&self, policy: &[usize]) -> Result<taskmodel::PolicyScore, StageError> {
        self.truth
            .score(policy)
            .map_err(|e| StageError::new(format!("scoring: {e}")))
    }

    /// The summary of the policy learned at the stage's `seed` (`own`) and at the derived
    /// seeds.
    fn summary(
        &self,
        own: &Learned,
        derived: &[Learned],
        settings: BirlSettings,
        seed: u64,
    ) -> Result<ImitateSummary, StageError> {
        let task = self.task;
        let score = self.score(&own.policy)?;
        let (mut all_correct, mut correct_sum) = (0, 0usize);
        for l in derived {
            let s = self.score(&l.policy)?;
            correct_sum += s.correct;
            all_correct += usize::from(s.correct == s.total);
        }
        let mut demonstrated_states: Vec<usize> = self.indexed.iter().map(|q| q.state).collect();
        demonstrated_states.sort_unstable();
        demonstrated_states.dedup();
        let seeds = derived.len();
        Ok(ImitateSummary {
            task: task.name().to_string(),
            settings,
            seed,
            pairs: self.indexed.len(),
            recognition_errors: self.recognition_errors,
            pairs_with_truth: self
                .indexed
                .iter()
                .filter(|q| q.demonstrated.is_some())
                .count(),
            states_demonstrated: demonstrated_states.len(),
            policy: action_names(task, &own.policy),
            ties: own.ties.iter().map(|t| action_names(task, t)).collect(),
            scored: score.total,
            correct: score.correct,
            wrong: score
                .wrong_states
                .iter()
                .map(|&x| {
                    let a = &task.actions()[own.policy[x]].name;
                    format!("{}: {a}", task.state_name(x))
                })
                .collect(),
            seeds,
            seeds_all_correct: all_correct,
            mean_correct: if seeds == 0 {
                0.0
            } else {
                correct_sum as f64 / seeds as f64
            },
        })
    }

    /// The per-state table as Markdown (the text's body) and as CSV.
    fn tables(
        &self,
        own: &Learned,
        summary: &ImitateSummary,
    ) -> Result<(Table, String), StageError> {
        let fig = |e: figures::FigureError| StageError::new(format!("imitation table: {e}"));
        let task = self.task;
        let mut md = Table::new([
            "state",
            "demonstrated",
            "recognised",
            "learned (ours)",
            &format!("optimal ({})", self.truth_name),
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
            let here: Vec<IndexedPair> = self
                .indexed
                .iter()
                .copied()
                .filter(|q| q.state == x)
                .collect();
            let set = self.truth.sets[x].as_ref();
            if here.is_empty() && set.is_none() {
                continue;
            }
            let row = StateRow {
                state: x,
                pairs: &here,
                set,
                greedy: own.policy[x],
                ties: &summary.ties[x],
            };
            md.push_row(row.markdown(task)).map_err(fig)?;
            csv.push_row(row.csv(task)).map_err(fig)?;
        }
        Ok((md, csv.to_csv()))
    }

    /// The stage's Markdown: what was learned from, the per-state table `md`, the score.
    fn markdown(&self, summary: &ImitateSummary, md: &Table) -> String {
        let st = &summary.settings;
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
            "\nLearned policy optimal (greedy action in the {} set) in **{}/{}** \
             states{}. Over {} derived seeds: optimal in every state at {} seeds, {} correct \
             states on average.\n",
            self.truth_name,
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
        text
    }
}

/// One state of the per-state table: its pairs, the learned action and the optimal set.
struct StateRow<'a> {
    state: usize,
    /// The state's recognised pairs.
    pairs: &'a [IndexedPair],
    set: Option<&'a Vec<usize>>,
    greedy: usize,
    /// The learned tie set, by name.
    ties: &'a [String],
}

impl StateRow<'_> {
    fn demonstrated(&self, task: &Task) -> Vec<String> {
        self.pairs
            .iter()
            .map(|q| q.demonstrated.map_or_else(|| "?".into(), |d| name(task, d)))
            .collect()
    }

    /// Whether the greedy action is in the optimal set (`None`: the state has none).
    fn ok(&self) -> Option<bool> {
        self.set.map(|s| s.contains(&self.greedy))
    }

    fn markdown(&self, task: &Task) -> [String; 6] {
        let recognised: Vec<String> = self
            .pairs
            .iter()
            .map(|q| match q.demonstrated {
                Some(d) if d != q.action => format!("{} ✗", name(task, q.action)),
                _ => name(task, q.action),
            })
            .collect();
        let join = |v: &[String]| {
            if v.is_empty() {
                "–".to_string()
            } else {
                v.join(", ")
            }
        };
        [
            task.state_name(self.state),
            join(&self.demonstrated(task)),
            join(&recognised),
            ties_with_greedy(self.ties, &name(task, self.greedy)),
            self.set
                .map(|s| action_list(task, s))
                .unwrap_or_else(|| "–".into()),
            match self.ok() {
                Some(true) => "✓".into(),
                Some(false) => "✗".into(),
                None => "".into(),
            },
        ]
    }

    fn csv(&self, task: &Task) -> [String; 8] {
        let errors = self
            .pairs
            .iter()
            .filter(|q| q.demonstrated.is_some_and(|d| d != q.action))
            .count();
        let recognised: Vec<String> = self.pairs.iter().map(|q| name(task, q.action)).collect();
        [
            task.state_name(self.state),
            self.demonstrated(task).join(" "),
            recognised.join(" "),
            errors.to_string(),
            name(task, self.greedy),
            self.ties.join(" "),
            self.set
                .map(|s| action_list(task, s).replace(", ", " "))
                .unwrap_or_default(),
            self.ok().map(|b| b.to_string()).unwrap_or_default(),
        ]
    }
}

fn name(task: &Task, action: usize) -> String {
    task.actions()[action].name.clone()
}

//! `table1`: the paper's Table I. Exp. 1 learns from the error-free demonstration (Demo1),
//! Exp. 2 from the incomplete and inaccurate one (Demo2), each by BIRL on the extracted
//! model. At the stage's own seed it shows the learned policy (ties within `tie_tol`)
//! beside the paper's columns and counts the matching states; over `seeds` derived seeds it
//! counts the seeds passing each criterion (Exp. 1: greedy action in the Demo1 set in every
//! state; Exp. 2: equal to the paper's Learned2 in every state).

use engine::ParamError;
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Table};
use serde::{Deserialize, Serialize};
use taskmodel::{ActionSets, ColumnKind, DemoTable, Task};

use super::common::{
    BirlSettings, Learned, LearningInputs, action_list, action_names, birl_params, default_tie_tol,
    learn_all, own_and_derived_seeds, ties_with_greedy,
};
use crate::outputs::{output_tables, table_outputs};

pub struct Table1;

birl_params! {
    pub struct Table1Params {
        ..BirlSettings,
        /// Derived seeds over which the criteria are counted.
        #[serde(default = "default_seeds")]
        pub seeds: usize,
        /// Actions within this of the best Q-value are listed as ties.
        #[serde(default = "default_tie_tol")]
        pub tie_tol: f64,
        /// Demonstration column of Exp. 1 (its learned column is the paper's result).
        #[serde(default = "default_exp1")]
        pub exp1: String,
        /// Demonstration column of Exp. 2.
        #[serde(default = "default_exp2")]
        pub exp2: String,
    }
}

fn default_seeds() -> usize {
    20
}
fn default_exp1() -> String {
    "Demo1".into()
}
fn default_exp2() -> String {
    "Demo2".into()
}

/// One experiment's result at one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentRun {
    pub seed: u64,
    /// Greedy action names per state (`null` for states without a row in the table).
    pub policy: Vec<String>,
    pub ties: Vec<Vec<String>>,
    /// States where the greedy action meets the experiment's criterion, and the number of
    /// scored states.
    pub matching: usize,
    pub scored: usize,
    /// Greedy action in the ground-truth (Demo1) set, per scored state.
    pub optimal: usize,
    /// `state: action` where the criterion does not hold.
    pub failing: Vec<String>,
    pub passes: bool,
    pub reward: Vec<f64>,
    pub log_likelihood: f64,
    pub acceptance_rate: f64,
}

/// One experiment over the stage's seed and the derived seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSummary {
    /// Demonstration column and the paper's learned column.
    pub demonstration: String,
    pub paper_column: Option<String>,
    /// "in the ground-truth set in every state" or "equal to <column> in every state".
    pub criterion: String,
    pub pairs: usize,
    pub own: ExperimentRun,
    /// The paper's learned column scored by the same criterion, when it has one.
    pub paper_matching: Option<usize>,
    pub seeds: usize,
    pub seeds_passing: usize,
    /// States meeting the criterion, per derived seed.
    pub matching_per_seed: Vec<usize>,
    /// Derived seeds that fail, with the states where the criterion does not hold.
    pub failures: Vec<SeedFailure>,
}

/// A derived seed at which an experiment's criterion fails somewhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedFailure {
    pub seed: u64,
    /// `(Ball, Ball): GrR` for each failing state.
    pub states: Vec<String>,
}

/// The JSON summary of `table1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1Summary {
    pub task: String,
    pub settings: BirlSettings,
    pub tie_tol: f64,
    pub exp1: ExperimentSummary,
    pub exp2: ExperimentSummary,
}

/// What an experiment is scored against.
enum Criterion {
    /// The greedy action is in the ground-truth set.
    InSet,
    /// The greedy action equals the only action of this column's cell.
    Equals(ActionSets),
}

impl Criterion {
    fn holds(&self, truth: &ActionSets, state: usize, action: usize) -> Option<bool> {
        match self {
            Criterion::InSet => truth.sets[state].as_ref().map(|s| s.contains(&action)),
            Criterion::Equals(target) => target.sets[state].as_ref().map(|s| s == &vec![action]),
        }
    }
}

fn learned_column(demos: &DemoTable, demonstration: &str) -> Option<String> {
    demos
        .columns
        .iter()
        .find(|c| c.kind == ColumnKind::Learned && c.of.as_deref() == Some(demonstration))
        .map(|c| c.name.clone())
}

struct Experiment<'a> {
    task: &'a Task,
    mdp: &'a irl::Mdp,
    truth: &'a ActionSets,
    pairs: Vec<(usize, usize)>,
    criterion: Criterion,
    settings: BirlSettings,
    tie_tol: f64,
}

impl Experiment<'_> {
    /// The experiment at each of `seeds` (each run from a fresh stream with that seed).
    fn run(&self, ctx: &StageContext<'_>, seeds: &[u64]) -> Result<Vec<ExperimentRun>, StageError> {
        let learned = learn_all(
            ctx,
            self.mdp,
            &self.pairs,
            &self.settings,
            self.tie_tol,
            seeds,
        )?;
        Ok(seeds
            .iter()
            .zip(learned)
            .map(|(&seed, l)| self.score(seed, l))
            .collect())
    }

    /// States where the paper's column (`sets`) meets the criterion. The column lists one
    /// action per state (ties as sets in Learned1's (Ball, Ball)): it matches where any
    /// listed action does.
    fn paper_matching(&self, sets: &ActionSets) -> usize {
        sets.sets
            .iter()
            .enumerate()
            .filter(|(x, set)| {
                set.as_ref().is_some_and(|set| {
                    set.iter()
                        .any(|&a| self.criterion.holds(self.truth, *x, a) == Some(true))
                })
            })
            .count()
    }

    fn score(&self, seed: u64, l: Learned) -> ExperimentRun {
        let names = |a: usize| self.task.actions()[a].name.clone();
        let (mut matching, mut scored, mut optimal) = (0, 0, 0);
        let mut failing = Vec::new();
        for (x, &a) in l.policy.iter().enumerate() {
            if let Some(ok) = self.criterion.holds(self.truth, x, a) {
                scored += 1;
                matching += usize::from(ok);
                if !ok {
                    failing.push(format!("{}: {}", self.task.state_name(x), names(a)));
                }
            }
            optimal += usize::from(self.truth.contains(x, a));
        }
        ExperimentRun {
            seed,
            policy: action_names(self.task, &l.policy),
            ties: l.ties.iter().map(|t| action_names(self.task, t)).collect(),
            matching,
            scored,
            optimal,
            failing,
            passes: scored > 0 && matching == scored,
            reward: l.reward,
            log_likelihood: l.log_likelihood,
            acceptance_rate: l.acceptance_rate,
        }
    }
}

impl Stage for Table1 {
    type Params = Table1Params;
    const NAME: &'static str = "table1";
    const VERSION: u32 = 1;
    const DOC: &'static str = "Table I: Exp. 1 (Demo1) and Exp. 2 (Demo2) by BIRL, the paper's columns beside ours, criteria counted over derived seeds";
    const INPUTS: &'static [InputSpec] = &LearningInputs::specs(
        "Table I's demonstrations and the paper's learned columns (datasets/recycling/demos.yaml)",
    );
    const OUTPUTS: &'static [OutputSpec] = &table_outputs(
        (
            "table1.md",
            "Table I with the paper's columns beside ours, match counts and seed counts",
        ),
        (
            "table1.csv",
            "one row per state: demonstrations, the paper's and our learned actions and ties",
        ),
        (
            "table1.json",
            "settings, both experiments at the stage's seed and the per-seed counts",
        ),
    );

    fn validate(&self, p: &Table1Params) -> Vec<ParamError> {
        p.birl().validate(2 * p.seeds as u64, Some("seeds"))
    }

    fn run(&self, p: Table1Params, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let mdp = inputs.mdp(&settings)?;
        let setup = Setup {
            inputs: &inputs,
            mdp: &mdp,
            truth: inputs.demos.optimal_sets(),
            settings,
            tie_tol: p.tie_tol,
            seeds: own_and_derived_seeds(ctx.seed(), p.seeds),
        };
        let exp1 = setup.experiment(ctx, &p.exp1, false)?;
        let exp2 = setup.experiment(ctx, &p.exp2, true)?;
        ctx.metric("exp1_seeds_passing", exp1.seeds_passing as f64);
        ctx.metric("exp2_seeds_passing", exp2.seeds_passing as f64);
        ctx.metric("exp1_matching", exp1.own.matching as f64);
        ctx.metric("exp2_matching", exp2.own.matching as f64);
        let summary = Table1Summary {
            task: inputs.task.name().to_string(),
            settings,
            tie_tol: p.tie_tol,
            exp1,
            exp2,
        };
        let (md, csv) = render(&inputs.task, &inputs.demos, &summary)?;
        output_tables(ctx, md, csv, &summary)
    }
}

/// What both experiments share: the inputs, the model's MDP, the settings and the seeds.
struct Setup<'a> {
    inputs: &'a LearningInputs,
    mdp: &'a irl::Mdp,
    truth: ActionSets,
    settings: BirlSettings,
    tie_tol: f64,
    /// The stage's own seed, then the derived ones.
    seeds: Vec<u64>,
}

fn demo_error(e: taskmodel::DemoError) -> StageError {
    StageError::new(format!("demos: {e}"))
}

impl Setup<'_> {
    /// The experiment learning from the demonstration `column`, judged by optimality, or
    /// with `by_paper` (Exp. 2) by the paper's learned column when the table has one.
    fn experiment(
        &self,
        ctx: &StageContext<'_>,
        column: &str,
        by_paper: bool,
    ) -> Result<ExperimentSummary, StageError> {
        let demos = &self.inputs.demos;
        let paper_column = learned_column(demos, column);
        let (criterion, criterion_text) = match (by_paper, &paper_column) {
            (true, Some(c)) => (
                Criterion::Equals(demos.action_sets(c).map_err(demo_error)?),
                format!("equal to the paper's {c} in every state"),
            ),
            _ => (
                Criterion::InSet,
                format!(
                    "greedy action in the {} set in every state",
                    demos.columns[demos.ground_truth].name
                ),
            ),
        };
        let exp = Experiment {
            task: &self.inputs.task,
            mdp: self.mdp,
            truth: &self.truth,
            pairs: demos.pairs(column).map_err(demo_error)?,
            criterion,
            settings: self.settings,
            tie_tol: self.tie_tol,
        };
        let mut runs = exp.run(ctx, &self.seeds)?.into_iter();
        let own = runs.next().expect("the own seed is run");
        let paper_matching = match &paper_column {
            Some(c) => Some(exp.paper_matching(&demos.action_sets(c).map_err(demo_error)?)),
            None => None,
        };
        let mut matching_per_seed = Vec::with_capacity(self.seeds.len() - 1);
        let mut failures = Vec::new();
        for run in runs {
            matching_per_seed.push(run.matching);
            if !run.passes {
                failures.push(SeedFailure {
                    seed: run.seed,
                    states: run.failing,
                });
            }
        }
        let seeds_passing = matching_per_seed
            .iter()
            .filter(|&&m| m == own.scored)
            .count();
        Ok(ExperimentSummary {
            demonstration: column.to_string(),
            paper_column,
            criterion: criterion_text,
            pairs: exp.pairs.len(),
            own,
            paper_matching,
            seeds: matching_per_seed.len(),
            seeds_passing,
            matching_per_seed,
            failures,
        })
    }
}

fn cell(task: &Task, demos: &DemoTable, column: &str, state: usize) -> String {
    demos
        .action_sets(column)
        .ok()
        .and_then(|s| s.sets[state].clone())
        .map(|s| action_list(task, &s))
        .unwrap_or_else(|| "not demonstrated".into())
}

/// Our learned cell at `state`: the tie set, the scored greedy action in bold.
fn ours(run: &ExperimentRun, state: usize) -> String {
    ties_with_greedy(&run.ties[state], &run.policy[state])
}

fn table_error(e: figures::FigureError) -> StageError {
    StageError::new(format!("Table I: {e}"))
}

fn render(
    task: &Task,
    demos: &DemoTable,
    s: &Table1Summary,
) -> Result<(String, String), StageError> {
    let (e1, e2) = (&s.exp1, &s.exp2);
    let (md, csv) = state_tables(task, demos, s)?;
    let st = &s.settings;
    let mut text = format!(
        "# Table I: learning the recycling task from demonstrations\n\n\
         BIRL (PolicyWalk, MAP reward) on the extracted model: eta {}, gamma {}, rewards in \
         [-{r}, {r}] on a grid of {}, {} steps, seed {}. Ours: the learned greedy action in \
         **bold** (the one scored) among the actions whose Q-value is within {} of the best.\n\n",
        st.eta,
        st.gamma,
        st.delta,
        st.steps,
        e1.own.seed,
        s.tie_tol,
        r = st.rmax,
    );
    text.push_str(&md.to_markdown());
    text.push('\n');
    text.push_str(&counts_table(s)?.to_markdown());
    text.push_str(&format!(
        "\nSeeds passing: derived seeds (of {}) at which the criterion holds in every state \
         (target ≥ 19/20). Exp. 2's learned policy is also optimal (in the {} set) in {}/{} \
         states.\n",
        e1.seeds, demos.columns[demos.ground_truth].name, e2.own.optimal, e2.own.scored
    ));
    Ok((text, csv))
}

/// Table I proper, a row per state of the table: both demonstrations, the paper's learned
/// columns and ours, whether ours passes; as Markdown and as CSV.
fn state_tables(
    task: &Task,
    demos: &DemoTable,
    s: &Table1Summary,
) -> Result<(Table, String), StageError> {
    let (e1, e2) = (&s.exp1, &s.exp2);
    let col = |c: &Option<String>| c.clone().unwrap_or_else(|| "–".into());
    let headers = vec![
        "state".to_string(),
        e1.demonstration.clone(),
        format!("{} (paper)", col(&e1.paper_column)),
        "Exp. 1 (ours)".into(),
        "ok".into(),
        e2.demonstration.clone(),
        format!("{} (paper)", col(&e2.paper_column)),
        "Exp. 2 (ours)".into(),
        "ok".into(),
    ];
    let mut md = Table::new(headers)
        .with_align(&[Align::Left; 9])
        .map_err(table_error)?;
    let mut csv = Table::new([
        "state",
        e1.demonstration.as_str(),
        "paper_exp1",
        "ours_exp1",
        "ours_exp1_ties",
        "exp1_ok",
        e2.demonstration.as_str(),
        "paper_exp2",
        "ours_exp2",
        "ours_exp2_ties",
        "exp2_ok",
    ]);
    let truth = demos.optimal_sets();
    let learned2 = e2
        .paper_column
        .as_ref()
        .and_then(|c| demos.action_sets(c).ok());
    let mark = |b: bool| if b { "✓" } else { "✗" };
    let paper = |e: &ExperimentSummary, x: usize| {
        e.paper_column
            .as_ref()
            .map(|c| cell(task, demos, c, x))
            .unwrap_or_default()
    };
    for row in &demos.rows {
        let x = row.state;
        let action = |e: &ExperimentSummary| {
            task.action_index(&e.own.policy[x])
                .expect("own action name")
        };
        let (a1, a2) = (action(e1), action(e2));
        let ok1 = truth.contains(x, a1);
        let ok2 = match &learned2 {
            Some(l) => l.sets[x].as_ref() == Some(&vec![a2]),
            None => truth.contains(x, a2),
        };
        let (p1, p2) = (paper(e1, x), paper(e2, x));
        md.push_row([
            row.state_name.clone(),
            cell(task, demos, &e1.demonstration, x),
            p1.clone(),
            ours(&e1.own, x),
            mark(ok1).to_string(),
            cell(task, demos, &e2.demonstration, x),
            p2.clone(),
            ours(&e2.own, x),
            mark(ok2).to_string(),
        ])
        .map_err(table_error)?;
        csv.push_row([
            row.state_name.clone(),
            cell(task, demos, &e1.demonstration, x),
            p1,
            e1.own.policy[x].clone(),
            e1.own.ties[x].join(" "),
            ok1.to_string(),
            cell(task, demos, &e2.demonstration, x),
            p2,
            e2.own.policy[x].clone(),
            e2.own.ties[x].join(" "),
            ok2.to_string(),
        ])
        .map_err(table_error)?;
    }
    Ok((md, csv.to_csv()))
}

/// Per experiment: pairs, criterion, states matching (ours and the paper's), seeds passing.
fn counts_table(s: &Table1Summary) -> Result<Table, StageError> {
    let mut counts = Table::new([
        "experiment",
        "pairs",
        "criterion",
        "states (ours)",
        "states (paper)",
        "seeds passing",
    ])
    .with_align(&[
        Align::Left,
        Align::Right,
        Align::Left,
        Align::Right,
        Align::Right,
        Align::Right,
    ])
    .map_err(table_error)?;
    for (name, e) in [("Exp. 1", &s.exp1), ("Exp. 2", &s.exp2)] {
        counts
            .push_row([
                format!("{name} ({})", e.demonstration),
                e.pairs.to_string(),
                e.criterion.clone(),
                format!("{}/{}", e.own.matching, e.own.scored),
                e.paper_matching
                    .map(|m| format!("{m}/{}", e.own.scored))
                    .unwrap_or_else(|| "–".into()),
                format!("{}/{}", e.seeds_passing, e.seeds),
            ])
            .map_err(table_error)?;
    }
    Ok(counts)
}

//! `undemonstrated`: what the robot learns in a state nobody showed it. The paper's Exp. 2
//! leaves out one state, (E, Ball), and the robot still chooses the right action there; that
//! state has a single object, which one touch removes with certainty. This stage leaves out
//! each demonstrated state of the error-free demonstration in turn (all pairs of that state
//! removed, the rest kept), learns by BIRL at the stage's seed and at `seeds` derived seeds,
//! and reports per left-out state the learned action, whether it is optimal, how often over
//! the seeds, and what the learned action does there according to the model (removed /
//! same / invalid), so that "does nothing" is visible as what it is.

use engine::ParamError;
use std::collections::BTreeMap;

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, Table, format_fixed};
use serde::{Deserialize, Serialize};
use taskmodel::{ActionSets, SlotOutcome, Task, TransitionTensor, successor};

use super::common::{
    BirlSettings, DEMONSTRATION_INPUTS, Learned, LearningInputs, action_names, birl_params,
    default_demonstration, default_tie_tol, learn_all, own_and_derived_seeds,
};
use crate::outputs::{output_tables, table_outputs};

pub struct Undemonstrated;

birl_params! {
    pub struct UndemonstratedParams {
        ..BirlSettings,
        /// Derived seeds per left-out state, besides the stage's own (default 10).
        #[serde(default = "default_seeds")]
        pub seeds: usize,
        #[serde(default = "default_tie_tol")]
        pub tie_tol: f64,
        /// The demonstration states are left out of (default Demo1, the error-free one).
        #[serde(default = "default_demonstration")]
        pub demonstration: String,
    }
}

fn default_seeds() -> usize {
    10
}

/// What the model says the learned action does in the left-out state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionEffect {
    pub removed: f64,
    pub same: f64,
    pub invalid: f64,
}

/// One left-out state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeftOut {
    pub state: String,
    /// Objects in the state (1 or 2 for the recycling game).
    pub objects: usize,
    /// The demonstration's optimal set there.
    pub optimal: Vec<String>,
    /// Pairs removed from the demonstration.
    pub pairs_removed: usize,
    /// At the stage's seed: the greedy action, its ties, whether it is optimal.
    pub learned: String,
    pub ties: Vec<String>,
    pub learned_optimal: bool,
    pub effect: ActionEffect,
    /// Over the derived seeds: how often the greedy action there was optimal, and how often
    /// each action was learned.
    pub seeds: usize,
    pub seeds_optimal: usize,
    pub learned_counts: BTreeMap<String, usize>,
    /// Over the derived seeds: how often every *other* scored state stayed optimal.
    pub seeds_rest_optimal: usize,
}

/// `undemonstrated`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UndemonstratedSummary {
    pub demonstration: String,
    pub settings: BirlSettings,
    pub rows: Vec<LeftOut>,
}

impl Stage for Undemonstrated {
    type Params = UndemonstratedParams;
    const NAME: &'static str = "undemonstrated";
    const VERSION: u32 = 1;
    const DOC: &'static str = "each demonstrated state left out of the demonstration in turn: what BIRL learns there, whether it is optimal, over seeds";
    const INPUTS: &'static [InputSpec] = &DEMONSTRATION_INPUTS;
    const OUTPUTS: &'static [OutputSpec] = &table_outputs(
        (
            "undemonstrated.md",
            "per left-out state: optimal set, learned action, what it does, seeds optimal",
        ),
        ("undemonstrated.csv", "the same, one row per left-out state"),
        (
            "undemonstrated.json",
            "every row with the learned-action counts",
        ),
    );

    fn validate(&self, p: &UndemonstratedParams) -> Vec<ParamError> {
        p.birl().validate(p.seeds as u64, Some("seeds"))
    }

    fn run(&self, p: UndemonstratedParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let mdp = inputs.mdp(&settings)?;
        let pairs = inputs.demonstration_pairs(&p.demonstration)?;
        let truth = inputs.demos.optimal_sets();
        let seeds = own_and_derived_seeds(ctx.seed(), p.seeds);
        let mut states: Vec<usize> = pairs.iter().map(|&(x, _)| x).collect();
        states.dedup();
        let mut rows = Vec::new();
        for &x in &states {
            let kept: Vec<(usize, usize)> =
                pairs.iter().copied().filter(|&(y, _)| y != x).collect();
            let learned = learn_all(ctx, &mdp, &kept, &settings, p.tie_tol, &seeds)?;
            let removed = pairs.len() - kept.len();
            rows.push(left_out(&inputs, &truth, x, removed, &learned));
        }
        // Two-object states first (the question), then the single-object ones.
        rows.sort_by_key(|r| std::cmp::Reverse(r.objects));
        let optimal_two = rows
            .iter()
            .filter(|r| r.objects == 2 && r.learned_optimal)
            .count();
        ctx.metric("two_object_learned_optimal", optimal_two as f64);
        let summary = UndemonstratedSummary {
            demonstration: p.demonstration.clone(),
            settings,
            rows,
        };
        let (md, csv) =
            render(&summary).map_err(|e| StageError::new(format!("undemonstrated states: {e}")))?;
        output_tables(ctx, md, csv, &summary)
    }
}

/// The row of state `x`, its `pairs_removed` pairs left out, from what was learned without
/// them: at the stage's seed, then at the derived seeds.
fn left_out(
    inputs: &LearningInputs,
    truth: &ActionSets,
    x: usize,
    pairs_removed: usize,
    learned: &[Learned],
) -> LeftOut {
    let task = &inputs.task;
    let name = |a: usize| task.actions()[a].name.clone();
    let optimal_at = |policy: &[usize]| truth.contains(x, policy[x]);
    let rest_optimal = |policy: &[usize]| {
        truth
            .sets
            .iter()
            .enumerate()
            .filter(|(y, s)| *y != x && s.is_some())
            .all(|(y, _)| truth.contains(y, policy[y]))
    };
    let (own, derived) = (&learned[0], &learned[1..]);
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    let (mut seeds_optimal, mut seeds_rest) = (0, 0);
    for l in derived {
        *counts.entry(name(l.policy[x])).or_default() += 1;
        seeds_optimal += usize::from(optimal_at(&l.policy));
        seeds_rest += usize::from(rest_optimal(&l.policy));
    }
    let objects = task.state_slots(x).map_or(0, |s| {
        s.iter().filter(|&&o| o != task.empty_object()).count()
    });
    LeftOut {
        state: task.state_name(x),
        objects,
        optimal: truth.sets[x]
            .as_ref()
            .map(|s| action_names(task, s))
            .unwrap_or_default(),
        pairs_removed,
        learned: name(own.policy[x]),
        ties: action_names(task, &own.ties[x]),
        learned_optimal: optimal_at(&own.policy),
        effect: effect(task, &inputs.tensor, x, own.policy[x]),
        seeds: derived.len(),
        seeds_optimal,
        learned_counts: counts,
        seeds_rest_optimal: seeds_rest,
    }
}

/// The model's outcome probabilities of action `a` in state `x`.
fn effect(task: &Task, tensor: &TransitionTensor, x: usize, a: usize) -> ActionEffect {
    let row = tensor.row(a, x);
    let p = |o: SlotOutcome| {
        let y = successor(task, x, a, o);
        row[y]
    };
    let acts_on_object = task
        .state_slots(x)
        .is_some_and(|s| s[task.actions()[a].slot] != task.empty_object());
    if !acts_on_object {
        return ActionEffect {
            removed: 0.0,
            same: 1.0,
            invalid: 0.0,
        };
    }
    ActionEffect {
        removed: p(SlotOutcome::Removed),
        same: p(SlotOutcome::Same),
        invalid: p(SlotOutcome::Invalid),
    }
}

fn describe(e: &ActionEffect) -> String {
    let f = |v: f64| format_fixed(v, 2);
    let what = if e.same >= 0.95 {
        " (does nothing)"
    } else {
        ""
    };
    format!(
        "removed {} / same {} / invalid {}{what}",
        f(e.removed),
        f(e.same),
        f(e.invalid)
    )
}

/// A row per left-out state, as Markdown and as CSV.
fn tables(s: &UndemonstratedSummary) -> Result<(Table, String), figures::FigureError> {
    let mut md = Table::new([
        "left out",
        "objects",
        "optimal (Demo1)",
        "learned (stage seed)",
        "optimal?",
        "what the learned action does (model)",
        "seeds optimal",
        "learned over seeds",
        "rest optimal",
    ])
    .with_align(&[
        Align::Left,
        Align::Right,
        Align::Left,
        Align::Left,
        Align::Left,
        Align::Left,
        Align::Right,
        Align::Left,
        Align::Right,
    ])?;
    let mut csv = Table::new([
        "state",
        "objects",
        "optimal",
        "learned",
        "ties",
        "learned_optimal",
        "removed",
        "same",
        "invalid",
        "seeds",
        "seeds_optimal",
        "seeds_rest_optimal",
    ]);
    for r in &s.rows {
        let counts = r
            .learned_counts
            .iter()
            .map(|(a, n)| format!("{a} {n}"))
            .collect::<Vec<_>>()
            .join(", ");
        md.push_row([
            r.state.clone(),
            r.objects.to_string(),
            r.optimal.join(", "),
            if r.ties.len() > 1 {
                format!("{} (ties {})", r.learned, r.ties.join(", "))
            } else {
                r.learned.clone()
            },
            if r.learned_optimal { "yes" } else { "**no**" }.to_string(),
            describe(&r.effect),
            format!("{}/{}", r.seeds_optimal, r.seeds),
            counts,
            format!("{}/{}", r.seeds_rest_optimal, r.seeds),
        ])?;
        csv.push_row([
            r.state.clone(),
            r.objects.to_string(),
            r.optimal.join(" "),
            r.learned.clone(),
            r.ties.join(" "),
            u8::from(r.learned_optimal).to_string(),
            r.effect.removed.to_string(),
            r.effect.same.to_string(),
            r.effect.invalid.to_string(),
            r.seeds.to_string(),
            r.seeds_optimal.to_string(),
            r.seeds_rest_optimal.to_string(),
        ])?;
    }
    Ok((md, csv.to_csv()))
}

fn render(s: &UndemonstratedSummary) -> Result<(String, String), figures::FigureError> {
    let (md, csv) = tables(s)?;
    let two: Vec<&LeftOut> = s.rows.iter().filter(|r| r.objects == 2).collect();
    let one: Vec<&LeftOut> = s.rows.iter().filter(|r| r.objects == 1).collect();
    let seed_share = |rs: &[&LeftOut]| {
        let (ok, n) = rs
            .iter()
            .fold((0, 0), |(a, b), r| (a + r.seeds_optimal, b + r.seeds));
        format!("{ok}/{n}")
    };
    let mut text = format!(
        "# Undemonstrated states\n\n\
         Each state of {demo} is left out in turn (its pairs removed, the other pairs kept), \
         and BIRL learns from the rest (η {eta}, {steps} steps{refined}). \"Optimal\" is the \
         learned greedy action lying in {demo}'s set for that state; \"rest optimal\" counts \
         the seeds at which every other state stayed optimal; \"what the learned action \
         does\" is the model's outcome distribution for that action in that state.\n\n",
        demo = s.demonstration,
        eta = s.settings.eta,
        steps = s.settings.steps,
        refined = if s.settings.refine_map {
            ", refined MAP"
        } else {
            ""
        },
    );
    text.push_str(&md.to_markdown());
    text.push_str(&format!(
        "\nTwo-object states: optimal at the stage seed in {}/{}, over the derived seeds {}. \
         One-object states: {}/{}, over the seeds {}.\n",
        two.iter().filter(|r| r.learned_optimal).count(),
        two.len(),
        seed_share(&two),
        one.iter().filter(|r| r.learned_optimal).count(),
        one.len(),
        seed_share(&one),
    ));
    if let Some(paper) = s.rows.iter().find(|r| r.state == "(E, Ball)") {
        text.push_str(&format!(
            "\nThe paper's Exp. 2 leaves out (E, Ball), a single Large Ball, which a touch \
             removes with certainty: left out here it is learned optimal at {}/{} seeds \
             ({}).\n",
            paper.seeds_optimal,
            paper.seeds,
            describe(&paper.effect)
        ));
    }
    Ok((text, csv))
}

//! `experimentation_run` and `experimentation`: the paper's Sec. III remark that with an
//! inaccurate model the robot "may only be able to determine a sub-optimal policy and will
//! need to resort to experimentation to improve this policy", which the paper does not
//! test. Here it is tested:
//!
//! 1. the robot's model is the extracted one made deliberately inaccurate
//!    (`taskmodel::perturb_model` at a declared `level`);
//! 2. it learns the task from the error-free demonstration by BIRL on that model: a reward
//!    and the optimal policy for it, which the inaccurate model may make sub-optimal;
//! 3. it then acts in the simulated true world (`taskmodel::true_world`) with that reward
//!    fixed, counts the transitions it sees and replans after every episode
//!    (`irl::experiment`: Dirichlet posterior-mean model, ε-greedy actions).
//!
//! After every episode the policy is scored twice: states where its action is in the
//! demonstration's optimal set, and the value it loses against the optimal policy for the
//! same reward in the true world (mean over the scored states, exact). Experimentation can
//! fix what the model got wrong, not what the reward got wrong: the two scores tell these
//! apart. `experimentation` averages the runs per level and plots both against episodes.

use engine::ParamError;
use std::collections::BTreeMap;

use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::format_fixed;
use figures::{Align, LegendPosition, LineChart, Marker, Point, Series, SpreadStyle, Table};
use irl::{CountModel, ExperimentConfig, Mdp, ModelLearner};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use taskmodel::{TransitionTensor, goal_state, perturb_model, true_world};

use super::common::{
    BirlSettings, DEMONSTRATION_INPUTS, LearningInputs, birl_params, default_demonstration,
    learn_shared, mdp_of,
};
use crate::interval::{mean_sd, t_interval, wilson};
use crate::outputs::{figure_outputs, joined, output_figure, output_tables, table_outputs};

pub struct ExperimentationRun;

birl_params! {
    pub struct RunParams {
        /// How inaccurate the robot's model is: the weight of the random outcome distributions
        /// mixed into it, in [0, 1].
        pub level: f64,
        /// Repetition number (a label: the randomness comes from the instance's seed).
        pub repetition: usize,
        /// Episodes of experimentation (default 200).
        #[serde(default = "default_episodes")]
        pub episodes: usize,
        /// Actions per episode at most (default 10).
        #[serde(default = "default_max_steps")]
        pub max_steps: usize,
        /// Probability of a random action (default 0.1).
        #[serde(default = "default_epsilon")]
        pub epsilon: f64,
        /// Pseudo-observations the initial model is worth per state and action (default 5).
        #[serde(default = "default_strength")]
        pub prior_strength: f64,
        /// The demonstration the reward is learned from (default Demo1).
        #[serde(default = "default_demonstration")]
        pub demonstration: String,
        ..BirlSettings,
    }
}

// The defaults `experimentation_network_run` shares.
pub(super) fn default_episodes() -> usize {
    200
}
pub(super) fn default_max_steps() -> usize {
    10
}
pub(super) fn default_epsilon() -> f64 {
    0.1
}
fn default_strength() -> f64 {
    5.0
}

/// One run: the scores after every episode (index 0: the BIRL policy, before acting).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunResult {
    pub level: f64,
    pub repetition: usize,
    pub scored: usize,
    /// States whose action is in the demonstration's optimal set.
    pub correct: Vec<usize>,
    /// Mean over the scored states of V*(x) − V^π(x) in the true world, for the learned
    /// reward.
    pub value_loss: Vec<f64>,
    /// Actions taken per episode.
    pub actions: Vec<usize>,
    /// Largest |P_robot − P_true| over all entries at the start (how wrong the model was).
    pub model_error: f64,
    /// The settings the run used.
    pub demonstration: String,
    pub max_steps: usize,
    pub epsilon: f64,
    pub prior_strength: f64,
}

impl Stage for ExperimentationRun {
    type Params = RunParams;
    const NAME: &'static str = "experimentation_run";
    const VERSION: u32 = 1;
    const DOC: &'static str = "one run of experimentation: BIRL on a deliberately inaccurate model, then acting in the simulated world and replanning";
    const INPUTS: &'static [InputSpec] = &DEMONSTRATION_INPUTS;
    const OUTPUTS: &'static [OutputSpec] = &[OutputSpec::unpublished(
        "result",
        "run.json",
        "the states correct and the value loss after every episode",
    )];

    fn validate(&self, p: &RunParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::probability(&mut e, "level", p.level);
        crate::limits::probability(&mut e, "epsilon", p.epsilon);
        crate::limits::positive(&mut e, "prior_strength", p.prior_strength);
        crate::limits::repetitions(&mut e, "episodes", p.episodes, "episodes");
        crate::limits::repetitions(&mut e, "max_steps", p.max_steps, "steps per episode");
        e.extend(p.birl().validate(1, None));
        e
    }

    fn run(&self, p: RunParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let settings = p.birl();
        let inputs = LearningInputs::read(ctx, &settings)?;
        let seed = ctx.seed();
        let robot_model = perturb_model(
            &inputs.task,
            &inputs.tensor,
            p.level,
            &mut stream(seed, "perturbation"),
        )
        .map_err(|e| StageError::new(format!("param `level`: {e}")))?;
        let acting = Acting {
            level: p.level,
            repetition: p.repetition,
            episodes: p.episodes,
            max_steps: p.max_steps,
            epsilon: p.epsilon,
            prior_strength: p.prior_strength,
            demonstration: &p.demonstration,
            settings,
        };
        let (result, _) = act_and_score(ctx, &inputs, &acting, robot_model, |robot| {
            CountModel::new(robot.clone(), p.prior_strength)
                .map_err(|e| StageError::new(format!("param: {e}")))
        })?;
        ctx.metric("correct_before", result.correct[0] as f64);
        ctx.metric("correct_after", *result.correct.last().unwrap_or(&0) as f64);
        ctx.output_json("result", &result)
    }
}

/// A named random stream of the instance's seed.
pub(super) fn stream(seed: u64, name: &str) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(engine::base::seed::derive(seed, name))
}

/// The settings of one run's acting, whatever the robot learns its model with.
pub(super) struct Acting<'p> {
    pub level: f64,
    pub repetition: usize,
    pub episodes: usize,
    pub max_steps: usize,
    pub epsilon: f64,
    /// The count model's (recorded in the result; 0 for a learner that has none).
    pub prior_strength: f64,
    pub demonstration: &'p str,
    pub settings: BirlSettings,
}

/// What both variants share once the robot's initial model is known: BIRL from the
/// demonstration on that model, acting in the true world (the task's quirks on the extracted
/// model) with `learner` (made from the robot's initial MDP) and replanning, and the scores
/// after every episode. Returns the result and the learner after acting.
pub(super) fn act_and_score<L: ModelLearner>(
    ctx: &mut StageContext<'_>,
    inputs: &LearningInputs,
    acting: &Acting<'_>,
    robot_model: TransitionTensor,
    learner: impl FnOnce(&Mdp) -> Result<L, StageError>,
) -> Result<(RunResult, L), StageError> {
    let task = &inputs.task;
    let pairs = inputs.demonstration_pairs(acting.demonstration)?;
    let truth = inputs.demos.optimal_sets();
    let scored: Vec<usize> = (0..task.num_states())
        .filter(|&x| truth.sets[x].is_some())
        .collect();
    let seed = ctx.seed();
    let world_tensor =
        true_world(task, &inputs.tensor).map_err(|e| StageError::new(e.to_string()))?;
    let gamma = acting.settings.gamma;
    let robot = mdp_of(&robot_model, gamma)?;
    let world = mdp_of(&world_tensor, gamma)?;
    let learned = learn_shared(
        ctx,
        &robot,
        &pairs,
        &acting.settings,
        0.0,
        &mut stream(seed, "birl"),
    )?;
    let reward = learned.reward;
    let mut terminal = vec![false; task.num_states()];
    terminal[goal_state(task)] = true;
    terminal[task.invalid_state()] = true;
    let config = ExperimentConfig {
        episodes: acting.episodes,
        max_steps: acting.max_steps,
        epsilon: acting.epsilon,
        prior_strength: acting.prior_strength,
    };
    let mut model = learner(&robot)?;
    let log = irl::experiment_with(
        &world,
        &robot,
        &mut model,
        &reward,
        &terminal,
        &scored,
        &config,
        &mut stream(seed, "acting"),
    )
    .map_err(|e| StageError::new(format!("param: {e}")))?;
    let scores = Scorer::new(&world, &reward, &scored)?;
    let mut correct = Vec::with_capacity(log.policies.len());
    let mut value_loss = Vec::with_capacity(log.policies.len());
    let mut cache: BTreeMap<Vec<usize>, f64> = BTreeMap::new();
    for policy in &log.policies {
        correct.push(
            scored
                .iter()
                .filter(|&&x| truth.contains(x, policy[x]))
                .count(),
        );
        let loss = match cache.get(policy) {
            Some(&l) => l,
            None => {
                let l = scores.loss(policy)?;
                cache.insert(policy.clone(), l);
                l
            }
        };
        value_loss.push(loss);
    }
    let model_error = robot_model
        .p
        .iter()
        .flatten()
        .flatten()
        .zip(world_tensor.p.iter().flatten().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let result = RunResult {
        level: acting.level,
        repetition: acting.repetition,
        scored: scored.len(),
        correct,
        value_loss,
        actions: log.steps,
        model_error,
        demonstration: acting.demonstration.to_string(),
        max_steps: acting.max_steps,
        epsilon: acting.epsilon,
        prior_strength: acting.prior_strength,
    };
    Ok((result, model))
}

/// The optimal values of the true world for the learned reward, computed once.
struct Scorer<'a> {
    world: &'a Mdp,
    reward: &'a [f64],
    scored: &'a [usize],
    best: Vec<f64>,
}

impl<'a> Scorer<'a> {
    fn new(world: &'a Mdp, reward: &'a [f64], scored: &'a [usize]) -> Result<Self, StageError> {
        let best = world
            .policy_iteration(reward, None)
            .map_err(|e| StageError::new(format!("true world: {e}")))?
            .values;
        Ok(Scorer {
            world,
            reward,
            scored,
            best,
        })
    }

    fn loss(&self, policy: &[usize]) -> Result<f64, StageError> {
        let v = self
            .world
            .policy_values(policy, self.reward)
            .map_err(|e| StageError::new(format!("true world: {e}")))?;
        Ok(self
            .scored
            .iter()
            .map(|&x| (self.best[x] - v[x]).max(0.0))
            .sum::<f64>()
            / self.scored.len().max(1) as f64)
    }
}

pub struct Experimentation;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentationParams {
    /// Episodes shown in the table (the curves show all).
    #[serde(default = "default_shown")]
    pub table_episodes: Vec<usize>,
}

fn default_shown() -> Vec<usize> {
    vec![0, 1, 10, 25, 50, 100, 200]
}

/// One level's curves, averaged over its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelCurve {
    pub level: f64,
    pub runs: usize,
    pub scored: usize,
    pub mean_correct: Vec<f64>,
    /// Sample standard deviation over the runs of the states correct, per episode.
    pub sd_correct: Vec<f64>,
    /// Share of runs with every scored state correct, per episode.
    pub all_correct: Vec<f64>,
    pub mean_value_loss: Vec<f64>,
    /// Sample standard deviation over the runs of the value loss, per episode.
    pub sd_value_loss: Vec<f64>,
    /// Runs whose value loss after the last episode is above / below the one before acting.
    pub runs_loss_worse: usize,
    pub runs_loss_better: usize,
    /// Mean and sample standard deviation over the runs of (value loss after the last
    /// episode − before acting): the paired change.
    pub mean_loss_change: f64,
    pub sd_loss_change: f64,
    pub mean_model_error: f64,
    pub mean_actions_per_episode: f64,
}

/// `experimentation`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentationSummary {
    pub episodes: usize,
    /// The first run's settings (every run is checked to share them).
    pub demonstration: String,
    pub max_steps: usize,
    pub epsilon: f64,
    pub prior_strength: f64,
    pub levels: Vec<LevelCurve>,
}

impl Stage for Experimentation {
    type Params = ExperimentationParams;
    const NAME: &'static str = "experimentation";
    const VERSION: u32 = 1;
    const DOC: &'static str = "experimentation runs -> policy optimality (states correct, value loss) against episodes, per inaccuracy level";
    const INPUTS: &'static [InputSpec] =
        &[InputSpec::many("runs", "every experimentation_run result")];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 7>(&[
        &table_outputs(
            (
                "experimentation.md",
                "per level: states correct, runs all correct and value loss at selected episodes",
            ),
            (
                "experimentation.csv",
                "level,episode,mean_correct,all_correct,mean_value_loss",
            ),
            ("experimentation.json", "the averaged curves per level"),
        ),
        &figure_outputs(
            ["correct_svg", "correct_png"],
            ["correct.svg", "correct.png"],
            "mean states correct against episodes, one curve per level",
        ),
        &figure_outputs(
            ["loss_svg", "loss_png"],
            ["value_loss.svg", "value_loss.png"],
            "mean value loss against episodes, one curve per level",
        ),
    ]);

    fn run(&self, p: ExperimentationParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let runs: Vec<RunResult> = ctx.inputs_json("runs")?;
        if runs.is_empty() {
            return Err(StageError::new("input `runs` holds no results"));
        }
        let first = &runs[0];
        let episodes = first.correct.len().saturating_sub(1);
        let same = |r: &RunResult| {
            r.correct.len() == episodes + 1
                && r.demonstration == first.demonstration
                && r.max_steps == first.max_steps
                && r.epsilon == first.epsilon
                && r.prior_strength == first.prior_strength
        };
        if let Some(r) = runs.iter().find(|r| !same(r)) {
            return Err(StageError::new(format!(
                "run at level {} repetition {} has other settings than the first run                  ({} episodes, {}, max_steps {}, epsilon {}, prior_strength {} against {episodes}, {}, {}, {}, {})",
                r.level,
                r.repetition,
                r.correct.len().saturating_sub(1),
                r.demonstration,
                r.max_steps,
                r.epsilon,
                r.prior_strength,
                first.demonstration,
                first.max_steps,
                first.epsilon,
                first.prior_strength
            )));
        }
        let mut by_level: BTreeMap<u64, Vec<&RunResult>> = BTreeMap::new();
        for r in &runs {
            by_level.entry(r.level.to_bits()).or_default().push(r);
        }
        let mut levels: Vec<LevelCurve> = by_level
            .values()
            .map(|rs| level_curve(rs, episodes))
            .collect();
        levels.sort_by(|a, b| a.level.total_cmp(&b.level));
        let summary = ExperimentationSummary {
            episodes,
            demonstration: first.demonstration.clone(),
            max_steps: first.max_steps,
            epsilon: first.epsilon,
            prior_strength: first.prior_strength,
            levels,
        };
        // Per level (named by its percentage): what sweeps over the settings tabulate.
        for l in &summary.levels {
            let at = format!("l{}", (l.level * 100.0).round() as i64);
            ctx.metric(&format!("{at}_loss_change"), l.mean_loss_change);
            ctx.metric(&format!("{at}_loss_after"), l.mean_value_loss[episodes]);
            ctx.metric(&format!("{at}_all_correct_after"), l.all_correct[episodes]);
        }
        let fig = |e: figures::FigureError| StageError::new(format!("experimentation: {e}"));
        let (md, csv) = tables(&summary, &p.table_episodes).map_err(fig)?;
        output_tables(ctx, md, csv, &summary)?;
        for (name, chart) in [
            ("correct", chart(&summary, Metric::Correct)),
            ("loss", chart(&summary, Metric::Loss)),
        ] {
            let (svg, png) = (format!("{name}_svg"), format!("{name}_png"));
            output_figure(ctx, &svg, &png, &chart, (1080, 720), fig)?;
        }
        Ok(())
    }
}

/// One level's runs averaged per episode (sums in the runs' order).
pub(super) fn level_curve(rs: &[&RunResult], episodes: usize) -> LevelCurve {
    let n = rs.len() as f64;
    let per_episode = |f: &dyn Fn(&RunResult, usize) -> f64| -> (Vec<f64>, Vec<f64>) {
        (0..=episodes)
            .map(|k| {
                let values: Vec<f64> = rs.iter().map(|r| f(r, k)).collect();
                let (mean, sd, _) = mean_sd(&values);
                (mean, sd)
            })
            .unzip()
    };
    let total_actions: usize = rs.iter().map(|r| r.actions.iter().sum::<usize>()).sum();
    let (mean_correct, sd_correct) = per_episode(&|r, k| r.correct[k] as f64);
    let (all_correct, _) = per_episode(&|r, k| f64::from(u8::from(r.correct[k] == r.scored)));
    let (mean_value_loss, sd_value_loss) = per_episode(&|r, k| r.value_loss[k]);
    let change = |r: &RunResult| r.value_loss[episodes] - r.value_loss[0];
    let changes: Vec<f64> = rs.iter().map(|r| change(r)).collect();
    let (mean_loss_change, sd_loss_change, _) = mean_sd(&changes);
    LevelCurve {
        level: rs[0].level,
        runs: rs.len(),
        scored: rs[0].scored,
        mean_correct,
        sd_correct,
        all_correct,
        mean_value_loss,
        sd_value_loss,
        runs_loss_worse: rs.iter().filter(|r| change(r) > 1e-12).count(),
        runs_loss_better: rs.iter().filter(|r| change(r) < -1e-12).count(),
        mean_loss_change,
        sd_loss_change,
        mean_model_error: rs.iter().map(|r| r.model_error).sum::<f64>() / n,
        mean_actions_per_episode: total_actions as f64 / (n * episodes.max(1) as f64),
    }
}

/// Whether acting changed the value loss, by the 95 % t interval of the runs' paired change
/// (after the last episode − before acting): *lowered* or *raised* when the interval
/// excludes 0, else *did not significantly change*.
pub fn loss_verdict(l: &LevelCurve) -> &'static str {
    match t_interval(l.mean_loss_change, l.sd_loss_change, l.runs) {
        Some(i) if i.hi < 0.0 => "lowered",
        Some(i) if i.lo > 0.0 => "raised",
        _ => "did not significantly change",
    }
}

fn dash() -> String {
    "–".to_string()
}

/// One sentence per level: what acting did to the value loss and to the runs with every
/// state correct, from the numbers.
fn verdicts(s: &ExperimentationSummary) -> String {
    let mut out = String::from("What acting did, per level (computed from the table):\n\n");
    for l in &s.levels {
        let last = s.episodes;
        let all = |k: usize| (l.all_correct[k] * l.runs as f64).round() as usize;
        out.push_str(&format!(
            "- level {}: acting {} the value loss ({} → {}, paired change {} with 95 % t \
             interval {}); it ended higher than it started in {}/{} runs and lower in {}/{}; \
             runs with every state correct {}/{} → {}/{}.\n",
            l.level,
            loss_verdict(l),
            format_fixed(l.mean_value_loss[0], 3),
            format_fixed(l.mean_value_loss[last], 3),
            format_fixed(l.mean_loss_change, 3),
            t_interval(l.mean_loss_change, l.sd_loss_change, l.runs)
                .map_or_else(dash, |i| i.brackets(1.0, 3)),
            l.runs_loss_worse,
            l.runs,
            l.runs_loss_better,
            l.runs,
            all(0),
            l.runs,
            all(last),
            l.runs
        ));
    }
    out
}

#[derive(Clone, Copy)]
enum Metric {
    Correct,
    Loss,
}

fn chart(s: &ExperimentationSummary, metric: Metric) -> LineChart {
    let scored = s.levels.first().map_or(0, |l| l.scored);
    let (title, y) = match metric {
        Metric::Correct => (
            "Experimentation: states correct (mean over runs, 95 % t band)",
            format!("states correct (of {scored})"),
        ),
        Metric::Loss => (
            "Experimentation: value loss (mean over runs, 95 % t band)",
            "value lost against the optimal policy, per state".to_string(),
        ),
    };
    let mut c = LineChart::new(title, "episodes of experimentation", y);
    c.legend = match metric {
        Metric::Correct => LegendPosition::LowerRight,
        Metric::Loss => LegendPosition::UpperRight,
    };
    let markers = [
        Marker::Circle,
        Marker::Square,
        Marker::Triangle,
        Marker::Diamond,
        Marker::Cross,
    ];
    let mut lowest = f64::INFINITY;
    for (i, l) in s.levels.iter().enumerate() {
        let (values, sds) = match metric {
            Metric::Correct => (&l.mean_correct, &l.sd_correct),
            Metric::Loss => (&l.mean_value_loss, &l.sd_value_loss),
        };
        let points = values
            .iter()
            .zip(sds)
            .enumerate()
            .map(|(k, (&v, &sd))| match t_interval(v, sd, l.runs) {
                Some(i) => Point::with_sd(k as f64, v, i.half_width()),
                None => Point::new(k as f64, v),
            })
            .collect::<Vec<Point>>();
        lowest = points
            .iter()
            .map(|p| p.y - p.sd.unwrap_or(0.0))
            .fold(lowest, f64::min);
        c = c.with_series(
            Series::new(
                format!("inaccuracy level {} ({} runs)", l.level, l.runs),
                points,
            )
            .spread(SpreadStyle::Band)
            .marker(if values.len() > 25 {
                Marker::None
            } else {
                markers[i % markers.len()]
            }),
        );
    }
    if let (Metric::Correct, Some(l)) = (metric, s.levels.first()) {
        // Fitted to the curves and their bands (whole states), with a third of the height
        // free below them for the legend in the lower right.
        let top = l.scored as f64 + 0.5;
        let low = lowest.min(top - 1.0).floor();
        c = c.y_range((low - (top - low) / 2.0).max(0.0).floor(), top);
    }
    c
}

fn tables(
    s: &ExperimentationSummary,
    shown: &[usize],
) -> Result<(String, String), figures::FigureError> {
    let mut csv = Table::new([
        "level",
        "episode",
        "mean_correct",
        "all_correct",
        "mean_value_loss",
    ]);
    for l in &s.levels {
        for k in 0..=s.episodes {
            csv.push_row([
                l.level.to_string(),
                k.to_string(),
                l.mean_correct[k].to_string(),
                l.all_correct[k].to_string(),
                l.mean_value_loss[k].to_string(),
            ])?;
        }
    }
    let shown: Vec<usize> = shown.iter().copied().filter(|&k| k <= s.episodes).collect();
    let mut headers = vec![
        "level".to_string(),
        "model error".to_string(),
        "".to_string(),
    ];
    headers.extend(shown.iter().map(|k| format!("episode {k}")));
    let mut align = vec![Align::Right; headers.len()];
    align[2] = Align::Left;
    let mut md = Table::new(headers).with_align(&align)?;
    for l in &s.levels {
        for (what, values, digits) in [
            ("states correct (mean)", &l.mean_correct, 2),
            ("runs all correct", &l.all_correct, 0),
            ("value loss (mean)", &l.mean_value_loss, 3),
        ] {
            let mut row = vec![
                if what.starts_with("states") {
                    format!("{}", l.level)
                } else {
                    String::new()
                },
                if what.starts_with("states") {
                    format_fixed(l.mean_model_error, 2)
                } else {
                    String::new()
                },
                what.to_string(),
            ];
            let sds = match what {
                "states correct (mean)" => Some(&l.sd_correct),
                "value loss (mean)" => Some(&l.sd_value_loss),
                _ => None,
            };
            row.extend(shown.iter().map(|&k| {
                let ci = sds
                    .and_then(|sd| t_interval(values[k], sd[k], l.runs))
                    .map_or_else(String::new, |i| format!(" {}", i.brackets(1.0, digits)));
                if what == "runs all correct" {
                    let all = (values[k] * l.runs as f64).round() as usize;
                    let ci = wilson(all, l.runs)
                        .map_or_else(String::new, |i| format!(" {}", i.brackets(100.0, 0)));
                    format!("{} %{ci}", format_fixed(100.0 * values[k], digits))
                } else {
                    format!("{}{ci}", format_fixed(values[k], digits))
                }
            }));
            md.push_row(row)?;
        }
    }
    let mut text = format!(
        "# Experimentation: improving a policy learned on an inaccurate model\n\n\
         **Beyond what the paper reports.** The paper (Sec. III) says that with an \
         inaccurate model the robot may learn a sub-optimal policy and \"will need to \
         resort to experimentation to improve this policy\", without testing it. Here the \
         robot's model is the extracted one with every (object, primitive) outcome \
         distribution mixed with a random one at the given **inaccuracy level** (0: the \
         extracted model; 1: random; outcomes the task rules out stay impossible). It \
         learns a reward from {demo} by BIRL on that model, then acts in the simulated true \
         world with that reward fixed: ε-greedy (ε = {eps}) on its current policy, episodes \
         from a random demonstrated state until the goal, the invalid state or {max} \
         actions, the model re-estimated from its counts (Dirichlet posterior mean whose \
         prior is its initial model worth {strength} observations per state and action) \
         and the policy replanned after every episode. Episode 0 is the BIRL policy before \
         any experimentation. \"Model error\" is the largest difference between the \
         robot's initial model and the true world, averaged over runs (at level 0 it is the \
         quirk the extracted model lacks). The value loss is the learned reward's value lost \
         against its optimal policy in the true world; it can reach 0 while some states \
         stay wrong, when the reward itself was learned wrong.\n\n",
        demo = s.demonstration,
        eps = s.epsilon,
        max = s.max_steps,
        strength = s.prior_strength,
    );
    text.push_str(&md.to_markdown());
    text.push_str(
        "\nIn brackets: 95 % intervals over the runs (Student's t for the means, Wilson for \
         the share of runs with every state correct).\n\n",
    );
    text.push_str(&verdicts(s));
    if let Some(l) = s.levels.last() {
        text.push_str(&format!(
            "\n{} episodes; about {} actions per episode.\n",
            s.episodes,
            format_fixed(l.mean_actions_per_episode, 1)
        ));
    }
    Ok((text, csv.to_csv()))
}

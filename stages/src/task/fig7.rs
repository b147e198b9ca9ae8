//! `fig7`: the paper's Fig. 7, the learned policy executed from (Box, ball). The policy is
//! Table I's Exp. 1 result at `table1`'s own seed (BIRL from the error-free Demo1, read from
//! `table1.summary`), and it acts in the simulated true world (`taskmodel::true_world`: the
//! extracted model plus the task's quirks, e.g. a right tap blocked by a left object), where
//! every action may fail. The stage draws the first rollouts as a strip of states, actions
//! and outcomes (SVG, PNG), records them as MCAP (`archive`'s demonstration format, the robot
//! as the performer), and counts success and steps to the goal over many rollouts, beside
//! the exact values of the Markov chain the policy induces in the same world.

use engine::ParamError;
use std::collections::BTreeMap;

use archive::{DemoStep, Demonstrations, Transition};
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use figures::{Align, EpisodeStrip, Glyph, GlyphShape, StripFrame, StripRow, StripStep};
use figures::{Table, format_fixed, palette};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use taskmodel::{Rollout, RolloutEnd, Task, best_goal_probability, goal_time, rollout, true_world};

use super::common::{shared_task, shared_tensor};
use super::table1::Table1Summary;
use crate::interval::wilson;
use crate::outputs::{described_figure_outputs, joined};

pub struct Fig7;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fig7Params {
    /// The initial state (default the paper's "(Box, ball)").
    #[serde(default = "default_start")]
    pub start: String,
    /// Rollouts from `start` (default 1000).
    #[serde(default = "default_rollouts")]
    pub rollouts: usize,
    /// Rollouts from every other start state, for the table (default 200).
    #[serde(default = "default_per_state")]
    pub rollouts_per_state: usize,
    /// An episode stops after this many actions (default 20).
    #[serde(default = "default_max_steps")]
    pub max_steps: usize,
    /// Rollouts drawn in the strip (the first ones, default 3).
    #[serde(default = "default_shown")]
    pub shown: usize,
    /// Rollouts recorded in the MCAP file (the first ones, default 20).
    #[serde(default = "default_recorded")]
    pub recorded: usize,
    /// Which Table I experiment's policy to execute: `exp1` (default) or `exp2`.
    #[serde(default = "default_experiment")]
    pub experiment: String,
}

fn default_start() -> String {
    "(Box, ball)".into()
}
fn default_rollouts() -> usize {
    1000
}
fn default_per_state() -> usize {
    200
}
fn default_max_steps() -> usize {
    20
}
fn default_shown() -> usize {
    3
}
fn default_recorded() -> usize {
    20
}
fn default_experiment() -> String {
    "exp1".into()
}

/// Sampled and exact statistics of the policy from one start state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartStats {
    pub start: String,
    pub rollouts: usize,
    pub successes: usize,
    pub invalid: usize,
    pub out_of_steps: usize,
    /// Mean actions over the successful rollouts (`null` without one).
    pub mean_steps: Option<f64>,
    /// The Markov chain's P(goal within `max_steps`) and E[actions | goal].
    pub exact_success: f64,
    pub exact_mean_steps: Option<f64>,
    /// The largest P(goal within `max_steps`) any policy reaches from this start in the
    /// same world (`taskmodel::best_goal_probability`): the ceiling of the success rate.
    pub best_success: f64,
}

/// One recorded step, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedStep {
    pub state: String,
    pub action: String,
    pub outcome: Option<String>,
    pub next_state: String,
}

/// A drawn rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShownRollout {
    pub index: usize,
    pub seed: u64,
    pub end: String,
    pub steps: Vec<NamedStep>,
}

/// `fig7`'s JSON output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig7Summary {
    pub experiment: String,
    /// The executed policy: action per state (Table I's learned greedy policy).
    pub policy: Vec<String>,
    pub start: String,
    pub max_steps: usize,
    pub from_start: StartStats,
    /// Rollout `i` from `start` uses `ChaCha8Rng::seed_from_u64(seeds[i])`.
    pub seeds: Vec<u64>,
    /// The first `recorded` rollouts are in the MCAP file.
    pub recorded: usize,
    pub shown: Vec<ShownRollout>,
    /// Every other non-terminal start state (`rollouts_per_state` each).
    pub by_start: Vec<StartStats>,
}

impl Stage for Fig7 {
    type Params = Fig7Params;
    const NAME: &'static str = "fig7";
    const VERSION: u32 = 2;
    const DOC: &'static str = "Fig. 7: Table I's learned policy executed in the simulated world from (Box, ball): strip, MCAP, success and steps over rollouts";
    const INPUTS: &'static [InputSpec] = &[
        super::common::TENSOR_INPUT,
        super::common::TASK_INPUT,
        InputSpec::one(
            "table1",
            "Table I's summary (table1.summary): the learned policy at the stage seed",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &joined::<_, 5>(&[
        &described_figure_outputs(
            ["svg", "png"],
            ["fig7.svg", "fig7.png"],
            [
                "the first rollouts from the start state as a strip of states, actions and outcomes",
                "the same strip as PNG",
            ],
        ),
        &[
            OutputSpec::published(
                "markdown",
                "fig7.md",
                "the drawn rollouts step by step, success and steps against the exact values, per start state",
            ),
            OutputSpec::published(
                "summary",
                "fig7.json",
                "the policy, the statistics, every rollout's seed, the drawn rollouts",
            ),
            OutputSpec::published(
                "mcap",
                "fig7.mcap",
                "the first rollouts as MCAP (archive's demonstration channels; the robot performs)",
            ),
        ],
    ]);

    fn validate(&self, p: &Fig7Params) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::repetitions(&mut e, "rollouts", p.rollouts, "rollouts");
        crate::limits::repetitions(
            &mut e,
            "rollouts_per_state",
            p.rollouts_per_state,
            "rollouts per state",
        );
        crate::limits::repetitions(&mut e, "max_steps", p.max_steps, "steps per rollout");
        e
    }

    fn run(&self, p: Fig7Params, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        if p.rollouts == 0 {
            return Err(StageError::new("param `rollouts` is 0; run at least one"));
        }
        let task = shared_task(ctx, "task")?;
        let model = shared_tensor(ctx, "tensor", "task")?;
        let world = true_world(&task, &model).map_err(|e| StageError::new(e.to_string()))?;
        let table1: Table1Summary = serde_json::from_str(ctx.input_text("table1")?)
            .map_err(|e| ctx.input_error("table1", e))?;
        let run = match p.experiment.as_str() {
            "exp1" => &table1.exp1.own,
            "exp2" => &table1.exp2.own,
            other => {
                return Err(StageError::new(format!(
                    "param `experiment` = `{other}`: expected exp1 or exp2"
                )));
            }
        };
        let policy = policy_indices(ctx, &task, &run.policy)?;
        let start = start_state(&task, &p.start)?;
        let stage_seed = ctx.seed();
        // Sweep members that differ only in BIRL settings mostly learn the same policy: their
        // rollouts, strip and records are then the same bytes, computed once per run.
        let key = drawn_key(ctx, &p, &run.policy, stage_seed)?;
        let drawn = ctx.memo::<DrawnMemo, Drawn>(&key, || {
            let execution = Execution {
                task: &task,
                world: &world,
                policy,
                max_steps: p.max_steps,
            };
            draw(&execution, &p, &run.policy, start, stage_seed)
        })?;
        let summary = &drawn.summary;
        ctx.metric(
            "success_rate",
            summary.from_start.successes as f64 / summary.from_start.rollouts as f64,
        );
        ctx.metric("exact_success", summary.from_start.exact_success);
        ctx.metric("best_success", summary.from_start.best_success);
        ctx.output("svg", drawn.svg.clone())?;
        ctx.output("png", drawn.png.clone())?;
        ctx.output("markdown", drawn.markdown.clone())?;
        ctx.output_json("summary", summary)?;
        ctx.output("mcap", drawn.mcap.clone())
    }
}

/// Marker type naming fig7's drawings in the run's memo.
struct DrawnMemo;

/// Everything `fig7` writes, as computed from the policy (not from the rest of `table1`).
struct Drawn {
    summary: Fig7Summary,
    svg: Vec<u8>,
    png: Vec<u8>,
    markdown: Vec<u8>,
    mcap: Vec<u8>,
}

/// What [`draw`] depends on, as bytes: the task's and the model's input bytes, the executed
/// policy, every param and the stage's seed.
fn drawn_key(
    ctx: &StageContext<'_>,
    p: &Fig7Params,
    policy: &[String],
    stage_seed: u64,
) -> Result<Vec<u8>, StageError> {
    let mut key = b"stages::fig7\0".to_vec();
    for name in ["task", "tensor"] {
        for item in ctx.inputs(name)? {
            key.extend_from_slice(&(item.len() as u64).to_le_bytes());
            key.extend_from_slice(item);
        }
    }
    // Debug writes every f64 so that it reads back to the same bits, and every field.
    key.extend_from_slice(format!("{p:?}\0{policy:?}\0").as_bytes());
    key.extend_from_slice(&stage_seed.to_le_bytes());
    Ok(key)
}

/// The rollouts of `execution` from `start` and what `fig7` draws and records of them.
fn draw(
    execution: &Execution<'_>,
    p: &Fig7Params,
    policy: &[String],
    start: usize,
    stage_seed: u64,
) -> Result<Drawn, StageError> {
    let task = execution.task;
    let seeds: Vec<u64> = (0..p.rollouts)
        .map(|i| engine::base::seed::derive(stage_seed, &format!("rollout {i}")))
        .collect();
    let runs = execution.rollouts(start, &seeds);
    let shown: Vec<ShownRollout> = runs
        .iter()
        .zip(&seeds)
        .take(p.shown.max(1))
        .enumerate()
        .map(|(i, (r, &seed))| ShownRollout {
            index: i,
            seed,
            end: end_name(r.end).to_string(),
            steps: named_steps(task, r),
        })
        .collect();
    let summary = Fig7Summary {
        experiment: p.experiment.clone(),
        policy: policy.to_vec(),
        start: p.start.clone(),
        max_steps: p.max_steps,
        from_start: execution.stats(start, &runs),
        seeds: seeds.clone(),
        recorded: p.recorded.min(p.rollouts),
        shown,
        by_start: execution.by_start(stage_seed, p.rollouts_per_state),
    };
    let strip = strip(task, &summary)?;
    let fig = |e: figures::FigureError| StageError::new(format!("Fig. 7: {e}"));
    let svg = strip.render_svg().map_err(fig)?;
    let (w, h) = natural(&svg);
    let png = strip.render_png(2 * w, 2 * h).map_err(fig)?;
    let mcap = mcap(task, &summary, &runs, &seeds, p.recorded, stage_seed)?;
    let markdown = markdown(&summary, task).map_err(fig)?;
    Ok(Drawn {
        summary,
        svg: svg.into_bytes(),
        png,
        markdown: markdown.into_bytes(),
        mcap,
    })
}

/// The policy of `table1`'s summary (action names) as the task's action indices, one per
/// state.
fn policy_indices(
    ctx: &StageContext<'_>,
    task: &Task,
    names: &[String],
) -> Result<Vec<usize>, StageError> {
    let policy: Vec<usize> = names
        .iter()
        .map(|name| {
            task.action_index(name).ok_or_else(|| {
                ctx.input_error(
                    "table1",
                    format!("the policy names action `{name}`, not one of the task's"),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    if policy.len() != task.num_states() {
        return Err(ctx.input_error(
            "table1",
            format!(
                "the policy has {} states, the task {}",
                policy.len(),
                task.num_states()
            ),
        ));
    }
    Ok(policy)
}

/// The param `start` as a state where there is something to do.
fn start_state(task: &Task, start: &str) -> Result<usize, StageError> {
    let x = task.parse_state(start).ok_or_else(|| {
        StageError::new(format!(
            "param `start` = `{start}`: unknown state; expected {}",
            task.state_name_hint()
        ))
    })?;
    if is_terminal(task, x) {
        return Err(StageError::new(format!(
            "param `start` = `{start}` is terminal; start where there is something to do"
        )));
    }
    Ok(x)
}

fn is_terminal(task: &Task, x: usize) -> bool {
    x == taskmodel::goal_state(task) || x == task.invalid_state()
}

/// The learned policy acting in the simulated true world.
struct Execution<'a> {
    task: &'a Task,
    world: &'a taskmodel::TransitionTensor,
    policy: Vec<usize>,
    max_steps: usize,
}

impl Execution<'_> {
    /// One rollout from `start` per seed, rollout `i` from a fresh stream of `seeds[i]`.
    fn rollouts(&self, start: usize, seeds: &[u64]) -> Vec<Rollout> {
        seeds
            .iter()
            .map(|&s| {
                rollout(
                    self.task,
                    self.world,
                    &self.policy,
                    start,
                    self.max_steps,
                    &mut ChaCha8Rng::seed_from_u64(s),
                )
            })
            .collect()
    }

    fn stats(&self, start: usize, runs: &[Rollout]) -> StartStats {
        stats(
            self.task,
            self.world,
            &self.policy,
            start,
            self.max_steps,
            runs,
        )
    }

    /// The statistics from every non-terminal state, `rollouts` each (seeds derived from
    /// the stage's and the state's name).
    fn by_start(&self, stage_seed: u64, rollouts: usize) -> Vec<StartStats> {
        let task = self.task;
        (0..task.num_states())
            .filter(|&x| !is_terminal(task, x))
            .map(|x| {
                let label = task.state_name(x);
                let seeds: Vec<u64> = (0..rollouts)
                    .map(|i| {
                        engine::base::seed::derive(
                            stage_seed,
                            &format!("start {label} rollout {i}"),
                        )
                    })
                    .collect();
                self.stats(x, &self.rollouts(x, &seeds))
            })
            .collect()
    }
}

/// The SVG's width and height attributes (the strip's natural size).
fn natural(svg: &str) -> (u32, u32) {
    let attr = |name: &str| {
        svg.split(&format!("{name}=\""))
            .nth(1)
            .and_then(|r| r.split('"').next())
            .and_then(|v| v.parse::<u32>().ok())
            .unwrap_or(600)
    };
    (attr("width"), attr("height"))
}

fn end_name(end: RolloutEnd) -> &'static str {
    match end {
        RolloutEnd::Goal => "goal",
        RolloutEnd::Invalid => "invalid",
        RolloutEnd::OutOfSteps => "out of steps",
    }
}

fn stats(
    task: &Task,
    world: &taskmodel::TransitionTensor,
    policy: &[usize],
    start: usize,
    max_steps: usize,
    runs: &[Rollout],
) -> StartStats {
    let count = |e: RolloutEnd| runs.iter().filter(|r| r.end == e).count();
    let successes = count(RolloutEnd::Goal);
    let steps: usize = runs
        .iter()
        .filter(|r| r.end == RolloutEnd::Goal)
        .map(|r| r.steps.len())
        .sum();
    let exact = goal_time(task, world, policy, start, max_steps);
    StartStats {
        start: task.state_name(start),
        rollouts: runs.len(),
        successes,
        invalid: count(RolloutEnd::Invalid),
        out_of_steps: count(RolloutEnd::OutOfSteps),
        mean_steps: (successes > 0).then(|| steps as f64 / successes as f64),
        exact_success: exact.success(),
        exact_mean_steps: exact.mean_steps_given_success(),
        best_success: best_goal_probability(task, world, start, max_steps),
    }
}

fn named_steps(task: &Task, r: &Rollout) -> Vec<NamedStep> {
    r.steps
        .iter()
        .map(|s| NamedStep {
            state: task.state_name(s.state),
            action: task.actions()[s.action].name.clone(),
            outcome: s.outcome.map(|o| o.name().to_string()),
            next_state: task.state_name(s.next),
        })
        .collect()
}

/// A glyph per task object: squares for boxes, circles for balls, sized by the object's
/// Size feature.
fn glyph(task: &Task, object: usize) -> Glyph {
    let o = &task.objects()[object];
    if o.is_empty {
        return Glyph::empty();
    }
    let feature = |name: &str| {
        o.features
            .iter()
            .find(|(v, _)| v == name)
            .map(|(_, s)| s.as_str())
    };
    let shape = match feature("Shape") {
        Some("box") => GlyphShape::Square,
        _ => GlyphShape::Circle,
    };
    let size = match feature("Size") {
        Some("small") => 0.5,
        Some("medium") => 0.75,
        _ => 1.0,
    };
    let colors = palette();
    Glyph {
        shape,
        size,
        color: colors[object % colors.len()],
        label: o.name.clone(),
    }
}

fn frame(task: &Task, x: usize, acting: Option<usize>) -> StripFrame {
    match task.state_slots(x) {
        Some(slots) => StripFrame {
            caption: task.state_name(x),
            slots: slots.iter().map(|&o| glyph(task, o)).collect(),
            invalid: false,
            acting,
        },
        None => StripFrame {
            caption: format!("{} (failed)", task.state_name(x)),
            slots: vec![Glyph::empty(); task.slots().len()],
            invalid: true,
            acting: None,
        },
    }
}

/// Frames drawn per row at most; a longer rollout ends with a note.
const MAX_FRAMES: usize = 7;

fn strip(task: &Task, s: &Fig7Summary) -> Result<EpisodeStrip, StageError> {
    let mut rows = Vec::new();
    for r in &s.shown {
        let parse = |name: &str| {
            task.parse_state(name)
                .ok_or_else(|| StageError::new(format!("unknown state `{name}` in a rollout")))
        };
        let mut frames = Vec::new();
        let mut steps = Vec::new();
        let mut x = parse(&s.start)?;
        for step in r.steps.iter().take(MAX_FRAMES - 1) {
            let a = task.action_index(&step.action).unwrap_or(0);
            frames.push(frame(task, x, Some(task.actions()[a].slot)));
            steps.push(StripStep {
                action: step.action.clone(),
                outcome: step.outcome.clone().unwrap_or_else(|| "nothing".into()),
            });
            x = parse(&step.next_state)?;
        }
        frames.push(frame(task, x, None));
        let more = r.steps.len().saturating_sub(MAX_FRAMES - 1);
        rows.push(StripRow {
            label: format!("rollout {}", r.index),
            note: format!(
                "{} after {} action{}{}",
                r.end,
                r.steps.len(),
                if r.steps.len() == 1 { "" } else { "s" },
                if more > 0 {
                    format!(" ({more} not drawn)")
                } else {
                    String::new()
                }
            ),
            frames,
            steps,
        });
    }
    let f = &s.from_start;
    Ok(EpisodeStrip {
        title: format!(
            "Fig. 7: the learned policy ({}) executed from {} in the simulated world — goal in {}/{} rollouts",
            match s.experiment.as_str() {
                "exp2" => "Table I, Exp. 2",
                _ => "Table I, Exp. 1",
            },
            s.start,
            f.successes,
            f.rollouts
        ),
        slot_names: task.slots().to_vec(),
        rows,
    })
}

fn mcap(
    task: &Task,
    s: &Fig7Summary,
    runs: &[Rollout],
    seeds: &[u64],
    recorded: usize,
    stage_seed: u64,
) -> Result<Vec<u8>, StageError> {
    let mut info = BTreeMap::new();
    info.insert("task".to_string(), task.name().to_string());
    info.insert(
        "performer".to_string(),
        "the robot, executing its learned policy (not a demonstrator)".to_string(),
    );
    info.insert(
        "policy".to_string(),
        format!("Table I {} at table1's stage seed", s.experiment),
    );
    info.insert(
        "world".to_string(),
        "simulated true world: the extracted model with the task's quirks".to_string(),
    );
    info.insert("start".to_string(), s.start.clone());
    info.insert("stage_seed".to_string(), stage_seed.to_string());
    info.insert(
        "episode_seeds".to_string(),
        seeds
            .iter()
            .take(recorded)
            .map(u64::to_string)
            .collect::<Vec<_>>()
            .join(","),
    );
    let mut steps = Vec::new();
    for (e, r) in runs.iter().take(recorded).enumerate() {
        for (k, st) in named_steps(task, r).into_iter().enumerate() {
            steps.push(DemoStep {
                episode: e as u32,
                step: k as u32,
                state: st.state,
                action: st.action,
                effects: None,
                recognition: None,
                transition: Some(Transition {
                    next_state: st.next_state,
                    outcome: st.outcome,
                }),
            });
        }
    }
    crate::recording::write_task_recording(task, &Demonstrations { info, steps })
        .map_err(|e| StageError::new(format!("writing the rollouts MCAP: {e}")))
}

fn opt(v: Option<f64>, d: usize) -> String {
    v.map_or("–".to_string(), |x| format_fixed(x, d))
}

fn markdown(s: &Fig7Summary, task: &Task) -> Result<String, figures::FigureError> {
    let f = &s.from_start;
    let rate = f.successes as f64 / f.rollouts as f64;
    let ci = wilson(f.successes, f.rollouts).map_or_else(String::new, |i| i.brackets(100.0, 1));
    let mut out = format!(
        "# Fig. 7: executing the learned policy from {start}\n\n\
         The policy is Table I's {exp} result (BIRL from {demo}, at the `table1` stage's own \
         seed). It acts in the simulated true world: the extracted model with the task's \
         quirks (a right tap with the left slot occupied leaves the ball in place), in which \
         every action may fail. An episode ends in the goal {goal}, in {inv} (failed), or \
         after {max} actions.\n\n\
         **From {start}: goal in {succ}/{n} rollouts ({pct} %, 95 % CI {ci} %); the Markov \
         chain of the policy in the same world gives {exact} %, and the best any policy can \
         reach there within {max} actions is {best} %. Mean actions to the goal (successful \
         rollouts): {mean}; exact {exact_mean}.** Failures: {invalid} in {inv}, {oos} out of \
         steps. What bounds the rate is the world: every action may fail, and an action whose \
         outcome is invalid ends the episode in {inv}. Rollout `i` uses `ChaCha8Rng::seed_from_u64(seeds[i])`, the seeds listed in \
         `fig7.json`; the first {rec} are in `fig7.mcap`.\n\n",
        start = s.start,
        exp = if s.experiment == "exp2" {
            "Exp. 2"
        } else {
            "Exp. 1"
        },
        demo = if s.experiment == "exp2" {
            "Demo2"
        } else {
            "Demo1"
        },
        goal = task.state_name(taskmodel::goal_state(task)),
        inv = task.invalid_state_name(),
        max = s.max_steps,
        succ = f.successes,
        n = f.rollouts,
        pct = format_fixed(100.0 * rate, 1),
        best = format_fixed(100.0 * f.best_success, 1),
        exact = format_fixed(100.0 * f.exact_success, 1),
        mean = opt(f.mean_steps, 2),
        exact_mean = opt(f.exact_mean_steps, 2),
        invalid = f.invalid,
        oos = f.out_of_steps,
        rec = s.recorded,
    );
    for r in &s.shown {
        out.push_str(&format!(
            "## Rollout {} (seed {}): {} after {} actions\n\n",
            r.index,
            r.seed,
            r.end,
            r.steps.len()
        ));
        let mut t =
            Table::new(["step", "state", "action", "outcome", "next state"]).with_align(&[
                Align::Right,
                Align::Left,
                Align::Left,
                Align::Left,
                Align::Left,
            ])?;
        for (k, st) in r.steps.iter().enumerate() {
            t.push_row([
                (k + 1).to_string(),
                st.state.clone(),
                st.action.clone(),
                st.outcome.clone().unwrap_or_else(|| "–".into()),
                st.next_state.clone(),
            ])?;
        }
        out.push_str(&t.to_markdown());
        out.push('\n');
    }
    out.push_str(&format!(
        "## From every start state ({} rollouts each)\n\n",
        s.by_start.first().map_or(0, |b| b.rollouts)
    ));
    let mut t = Table::new([
        "start",
        "policy action",
        "goal (sampled)",
        "goal (exact)",
        "best policy",
        "mean actions (sampled)",
        "mean actions (exact)",
    ])
    .with_align(&[
        Align::Left,
        Align::Left,
        Align::Right,
        Align::Right,
        Align::Right,
        Align::Right,
        Align::Right,
    ])?;
    for b in &s.by_start {
        let x = task.parse_state(&b.start).unwrap_or(0);
        t.push_row([
            b.start.clone(),
            s.policy.get(x).cloned().unwrap_or_default(),
            format!(
                "{} %",
                format_fixed(100.0 * b.successes as f64 / b.rollouts.max(1) as f64, 1)
            ),
            format!("{} %", format_fixed(100.0 * b.exact_success, 1)),
            format!("{} %", format_fixed(100.0 * b.best_success, 1)),
            opt(b.mean_steps, 2),
            opt(b.exact_mean_steps, 2),
        ])?;
    }
    out.push_str(&t.to_markdown());
    out.push_str(
        "\nThe paper shows one successful execution from (Box, ball) on the real robot; \
         here the strip shows the first rollouts whatever their end, and the rates say how \
         often the same policy succeeds in the simulated world.\n",
    );
    Ok(out)
}

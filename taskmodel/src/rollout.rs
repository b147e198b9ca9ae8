//! A policy executed in a world tensor (normally the simulated true world, [`crate::true_world`]):
//! sampled rollouts step by step, each step's slot outcome named, and the exact distribution
//! of the time to the goal from the Markov chain the policy induces, against which sampled
//! success rates and step counts can be checked.
//!
//! An episode ends in the goal state (every slot empty), in the invalid state (both are
//! absorbing in the task) or after `max_steps` actions.

use crate::extract::successor;
use crate::outcome::SlotOutcome;
use crate::task::Task;
use crate::tensor::TransitionTensor;

/// One executed action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutStep {
    pub state: usize,
    pub action: usize,
    pub next: usize,
    /// What happened to the acted-on slot; `None` when the slot was empty or the state was
    /// the invalid one (nothing to act on).
    pub outcome: Option<SlotOutcome>,
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RolloutEnd {
    Goal,
    Invalid,
    /// `max_steps` actions without reaching either.
    OutOfSteps,
}

/// A sampled episode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rollout {
    pub start: usize,
    pub steps: Vec<RolloutStep>,
    pub end: RolloutEnd,
}

impl Rollout {
    /// The last state reached.
    pub fn final_state(&self) -> usize {
        self.steps.last().map_or(self.start, |s| s.next)
    }
}

/// The state whose slots are all empty.
pub fn goal_state(task: &Task) -> usize {
    let empty = vec![task.empty_object(); task.slots().len()];
    task.state_from_slots(&empty)
        .expect("every task has the all-empty state")
}

/// The outcome that takes `x` to `next` under action `a`, if `a` acts on an object.
pub fn step_outcome(task: &Task, x: usize, a: usize, next: usize) -> Option<SlotOutcome> {
    let slots = task.state_slots(x)?;
    let action = task.actions().get(a)?;
    if slots[action.slot] == task.empty_object() {
        return None;
    }
    SlotOutcome::ALL
        .into_iter()
        .find(|&o| successor(task, x, a, o) == next)
}

/// Executes `policy` (an action per state) from `start` in `world`, one uniform number per
/// step ([`TransitionTensor::sample_next`]).
pub fn rollout<R: rand::Rng + ?Sized>(
    task: &Task,
    world: &TransitionTensor,
    policy: &[usize],
    start: usize,
    max_steps: usize,
    rng: &mut R,
) -> Rollout {
    let (goal, invalid) = (goal_state(task), task.invalid_state());
    let mut x = start;
    let mut steps = Vec::new();
    let end = loop {
        if x == goal {
            break RolloutEnd::Goal;
        }
        if x == invalid {
            break RolloutEnd::Invalid;
        }
        if steps.len() == max_steps {
            break RolloutEnd::OutOfSteps;
        }
        let a = policy[x];
        let next = world.sample_next(a, x, rng);
        steps.push(RolloutStep {
            state: x,
            action: a,
            next,
            outcome: step_outcome(task, x, a, next),
        });
        x = next;
    };
    Rollout { start, steps, end }
}

/// The exact distribution of the number of actions until the goal under `policy` from
/// `start`, up to `max_steps` actions.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalTime {
    /// `first_hit[t - 1]` = P(the goal is first reached after exactly `t` actions).
    pub first_hit: Vec<f64>,
    /// P(reaching the invalid state within `max_steps`).
    pub invalid: f64,
}

impl GoalTime {
    /// P(the goal within `max_steps` actions).
    pub fn success(&self) -> f64 {
        self.first_hit.iter().sum()
    }

    /// E[actions | goal reached within `max_steps`]; `None` when that has probability 0.
    pub fn mean_steps_given_success(&self) -> Option<f64> {
        let p = self.success();
        (p > 0.0).then(|| {
            self.first_hit
                .iter()
                .enumerate()
                .map(|(t, q)| (t + 1) as f64 * q)
                .sum::<f64>()
                / p
        })
    }
}

/// Propagates the state distribution of the chain `world[policy[x]][x][·]` from `start`,
/// removing the mass that enters the goal or the invalid state (sums in state order).
/// Starting in the goal gives `first_hit` all zero (no action needed; the caller decides how
/// to count that).
pub fn goal_time(
    task: &Task,
    world: &TransitionTensor,
    policy: &[usize],
    start: usize,
    max_steps: usize,
) -> GoalTime {
    let n = world.num_states();
    let (goal, invalid) = (goal_state(task), task.invalid_state());
    let mut first_hit = Vec::with_capacity(max_steps);
    let mut failed = 0.0;
    let mut d = vec![0.0; n];
    if start != goal && start != invalid {
        d[start] = 1.0;
    } else if start == invalid {
        failed = 1.0;
    }
    for _ in 0..max_steps {
        let mut next = vec![0.0; n];
        for (x, &mass) in d.iter().enumerate() {
            if mass == 0.0 {
                continue;
            }
            for (y, &p) in world.row(policy[x], x).iter().enumerate() {
                next[y] += mass * p;
            }
        }
        first_hit.push(next[goal]);
        failed += next[invalid];
        next[goal] = 0.0;
        next[invalid] = 0.0;
        d = next;
    }
    GoalTime {
        first_hit,
        invalid: failed,
    }
}

/// The largest probability any policy (even one that changes with the step) can give of
/// reaching the goal from `start` within `max_steps` actions in `world`: finite-horizon value
/// iteration, `V_0 = 1` at the goal and 0 elsewhere, `V_{t+1}(x) = max_a Σ_y P[a][x][y]
/// V_t(y)` away from the goal and the invalid state (sums in state order). The ceiling a
/// learned policy's success rate is judged against: what bounds it is the world, not the
/// learner.
pub fn best_goal_probability(
    task: &Task,
    world: &TransitionTensor,
    start: usize,
    max_steps: usize,
) -> f64 {
    let n = world.num_states();
    let (goal, invalid) = (goal_state(task), task.invalid_state());
    let mut v = vec![0.0; n];
    v[goal] = 1.0;
    for _ in 0..max_steps {
        let next: Vec<f64> = (0..n)
            .map(|x| {
                if x == goal {
                    return 1.0;
                }
                if x == invalid {
                    return 0.0;
                }
                (0..world.num_actions())
                    .map(|a| {
                        world
                            .row(a, x)
                            .iter()
                            .zip(&v)
                            .map(|(p, w)| p * w)
                            .sum::<f64>()
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        v = next;
    }
    v[start]
}

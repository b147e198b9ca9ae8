//! Finite Markov decision processes with state-only rewards: validated construction,
//! exact policy evaluation (LU), value iteration, policy iteration and Q-values, and a
//! [`PolicyWorkspace`] that lets a caller re-solve many models without allocating.
//!
//! Conventions follow the paper (Lopes, Melo, Montesano 2007, Sec. III):
//! `Q_r(x, a) = r(x) + gamma * sum_y P_a(x, y) V_r(y)`, with `V_r` the Bellman optimum.
//! The transition tensor is indexed `[action][state][next state]`.

use nalgebra::DMatrix;
use thiserror::Error;

use crate::lu::Lu;

/// How far a row of `P[a]` may sum away from 1.
pub const ROW_SUM_TOL: f64 = 1e-9;

/// Two Q-values closer than this (relative to the value scale) count as a tie when a
/// single greedy action is picked: floating-point noise must not decide between actions
/// that are exactly as good (Table I's "TcL, TcR").
pub const GREEDY_TIE_TOL: f64 = 1e-9;

/// Errors from building or solving an MDP. Messages name the action/state indices involved.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MdpError {
    #[error(
        "the MDP needs at least one action and one state (got {n_actions} actions, {n_states} states)"
    )]
    Empty { n_actions: usize, n_states: usize },
    #[error("gamma must be a number in [0, 1), got {gamma}")]
    Gamma { gamma: f64 },
    #[error(
        "P[action {action}] has {found} rows, expected {expected} (one per state, as action 0 has)"
    )]
    RowCount {
        action: usize,
        found: usize,
        expected: usize,
    },
    #[error(
        "P[action {action}][state {state}] has {found} entries, expected {expected} (one per next state)"
    )]
    RowLength {
        action: usize,
        state: usize,
        found: usize,
        expected: usize,
    },
    #[error(
        "P[action {action}][state {state}][next state {next}] = {value} is not a probability (must be finite and >= 0)"
    )]
    Entry {
        action: usize,
        state: usize,
        next: usize,
        value: f64,
    },
    #[error("P[action {action}][state {state}] sums to {sum}, expected 1 (within {ROW_SUM_TOL:e})")]
    RowSum {
        action: usize,
        state: usize,
        sum: f64,
    },
    #[error(
        "flat transition tensor has {found} entries, expected n_actions*n_states*n_states = {expected}"
    )]
    FlatLength { found: usize, expected: usize },
    #[error("reward has {found} entries, expected one per state ({expected})")]
    RewardLength { found: usize, expected: usize },
    #[error("reward of state {state} is {value}, expected a finite number")]
    RewardNotFinite { state: usize, value: f64 },
    #[error("policy has {found} entries, expected one per state ({expected})")]
    PolicyLength { found: usize, expected: usize },
    #[error("policy picks action {action} in state {state}, but valid actions are 0..{n_actions}")]
    PolicyAction {
        state: usize,
        action: usize,
        n_actions: usize,
    },
    #[error("value-iteration tolerance must be a positive number, got {tol}")]
    Tolerance { tol: f64 },
    #[error("{method} did not converge within {iterations} iterations")]
    NoConvergence {
        method: &'static str,
        iterations: usize,
    },
    #[error("I - gamma*P_pi is numerically singular; cannot evaluate the policy")]
    Singular,
}

/// A finite MDP: `n_states` states, `n_actions` actions, discount `gamma` in [0, 1) and the
/// transition tensor P, stored flat as `[action][state][next state]`.
///
/// Fields are private so that every `Mdp` in existence has passed validation.
#[derive(Debug, Clone, PartialEq)]
pub struct Mdp {
    n_states: usize,
    n_actions: usize,
    gamma: f64,
    p: Vec<f64>,
}

/// Q-values of every (state, action), stored row-major (`[state][action]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QValues {
    n_states: usize,
    n_actions: usize,
    values: Vec<f64>,
}

/// Result of [`Mdp::value_iteration`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValueSolution {
    /// Optimal values, accurate to the requested tolerance (sup norm).
    pub values: Vec<f64>,
    /// Greedy policy for `values` (first-index tie-break, see [`QValues::greedy_policy`]).
    pub policy: Vec<usize>,
    pub q: QValues,
    pub iterations: usize,
}

/// Result of [`Mdp::policy_iteration`].
#[derive(Debug, Clone, PartialEq)]
pub struct PolicySolution {
    /// An optimal policy: the fixed point of policy iteration from the given start.
    pub policy: Vec<usize>,
    /// Its exact value `(I - gamma P_pi)^-1 r`.
    pub values: Vec<f64>,
    pub q: QValues,
    /// Number of policy evaluations performed.
    pub iterations: usize,
}

/// The buffers of [`Mdp::policy_iteration_in`], reused from one solve to the next (any
/// model, any size): the policy system's LU, the values and the Q-values of the last
/// evaluation.
#[derive(Debug, Clone, Default)]
pub struct PolicyWorkspace {
    lu: Lu,
    values: Vec<f64>,
    /// Row-major `[state][action]`.
    q: Vec<f64>,
}

impl PolicyWorkspace {
    /// The exact value of the policy the last successful solve returned.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

/// Policy iteration stops after this many evaluations (it converges in far fewer; this only
/// guards against a non-terminating loop on pathological input).
const MAX_POLICY_ITERATIONS: usize = 10_000;

/// A discount is a number in [0, 1).
pub fn check_gamma(gamma: f64) -> Result<(), MdpError> {
    if (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(MdpError::Gamma { gamma })
    }
}

impl Mdp {
    /// Builds and validates an MDP from P as nested vectors `[action][state][next state]`.
    pub fn new(gamma: f64, p: Vec<Vec<Vec<f64>>>) -> Result<Self, MdpError> {
        let n_actions = p.len();
        let n_states = p.first().map_or(0, Vec::len);
        if n_actions == 0 || n_states == 0 {
            return Err(MdpError::Empty {
                n_actions,
                n_states,
            });
        }
        let mut flat = Vec::with_capacity(n_actions * n_states * n_states);
        for (action, rows) in p.iter().enumerate() {
            if rows.len() != n_states {
                return Err(MdpError::RowCount {
                    action,
                    found: rows.len(),
                    expected: n_states,
                });
            }
            for (state, row) in rows.iter().enumerate() {
                if row.len() != n_states {
                    return Err(MdpError::RowLength {
                        action,
                        state,
                        found: row.len(),
                        expected: n_states,
                    });
                }
                flat.extend_from_slice(row);
            }
        }
        Self::from_flat(n_states, n_actions, gamma, flat)
    }

    /// Builds and validates an MDP from a flat tensor, index `(a * n_states + x) * n_states + y`.
    pub fn from_flat(
        n_states: usize,
        n_actions: usize,
        gamma: f64,
        p: Vec<f64>,
    ) -> Result<Self, MdpError> {
        if n_actions == 0 || n_states == 0 {
            return Err(MdpError::Empty {
                n_actions,
                n_states,
            });
        }
        check_gamma(gamma)?;
        let expected = n_actions * n_states * n_states;
        if p.len() != expected {
            return Err(MdpError::FlatLength {
                found: p.len(),
                expected,
            });
        }
        for action in 0..n_actions {
            for state in 0..n_states {
                let start = (action * n_states + state) * n_states;
                check_row(action, state, &p[start..start + n_states])?;
            }
        }
        Ok(Self {
            n_states,
            n_actions,
            gamma,
            p,
        })
    }

    /// Replaces the distribution over next states after `action` in `state` by `row`
    /// (checked as [`Mdp::from_flat`] checks a row; on an error the MDP is unchanged).
    pub(crate) fn set_row(
        &mut self,
        action: usize,
        state: usize,
        row: &[f64],
    ) -> Result<(), MdpError> {
        if row.len() != self.n_states {
            return Err(MdpError::RowLength {
                action,
                state,
                found: row.len(),
                expected: self.n_states,
            });
        }
        check_row(action, state, row)?;
        let start = (action * self.n_states + state) * self.n_states;
        self.p[start..start + self.n_states].copy_from_slice(row);
        Ok(())
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// `P_a(x, y)`.
    pub fn p(&self, action: usize, state: usize, next: usize) -> f64 {
        self.p[(action * self.n_states + state) * self.n_states + next]
    }

    /// The distribution over next states after `action` in `state`.
    pub fn row(&self, action: usize, state: usize) -> &[f64] {
        let start = (action * self.n_states + state) * self.n_states;
        &self.p[start..start + self.n_states]
    }

    /// The whole tensor, flat, `[action][state][next state]`.
    pub fn transitions(&self) -> &[f64] {
        &self.p
    }

    /// P as nested vectors `[action][state][next state]` (e.g. for serialization).
    pub fn to_nested(&self) -> Vec<Vec<Vec<f64>>> {
        (0..self.n_actions)
            .map(|a| {
                (0..self.n_states)
                    .map(|x| self.row(a, x).to_vec())
                    .collect()
            })
            .collect()
    }

    pub(crate) fn check_reward(&self, r: &[f64]) -> Result<(), MdpError> {
        if r.len() != self.n_states {
            return Err(MdpError::RewardLength {
                found: r.len(),
                expected: self.n_states,
            });
        }
        if let Some((state, &value)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MdpError::RewardNotFinite { state, value });
        }
        Ok(())
    }

    pub(crate) fn check_policy(&self, policy: &[usize]) -> Result<(), MdpError> {
        if policy.len() != self.n_states {
            return Err(MdpError::PolicyLength {
                found: policy.len(),
                expected: self.n_states,
            });
        }
        if let Some((state, &action)) = policy
            .iter()
            .enumerate()
            .find(|(_, a)| **a >= self.n_actions)
        {
            return Err(MdpError::PolicyAction {
                state,
                action,
                n_actions: self.n_actions,
            });
        }
        Ok(())
    }

    /// `I - gamma * P_pi` as a dense matrix.
    pub(crate) fn policy_system(&self, policy: &[usize]) -> DMatrix<f64> {
        let n = self.n_states;
        DMatrix::from_fn(n, n, |x, y| {
            let identity = if x == y { 1.0 } else { 0.0 };
            identity - self.gamma * self.p(policy[x], x, y)
        })
    }

    /// Exact value of a fixed policy: solves `(I - gamma P_pi) V = r` by LU.
    pub fn policy_values(&self, policy: &[usize], r: &[f64]) -> Result<Vec<f64>, MdpError> {
        self.check_reward(r)?;
        self.check_policy(policy)?;
        self.policy_values_unchecked(policy, r)
    }

    fn policy_values_unchecked(&self, policy: &[usize], r: &[f64]) -> Result<Vec<f64>, MdpError> {
        let mut values = Vec::with_capacity(self.n_states);
        self.evaluate_into(policy, r, &mut Lu::default(), &mut values)?;
        Ok(values)
    }

    /// Solves `(I - gamma P_pi) V = r` into `values` with `lu`'s buffer: the matrix is
    /// [`Mdp::policy_system`]'s, entry by entry, and the LU is nalgebra's, operation by
    /// operation (see `lu`), so V is the same bits as `policy_system(policy).lu().solve(r)`.
    #[inline(always)]
    fn evaluate_into(
        &self,
        policy: &[usize],
        r: &[f64],
        lu: &mut Lu,
        values: &mut Vec<f64>,
    ) -> Result<(), MdpError> {
        let n = self.n_states;
        let system = lu.matrix_mut(n);
        for (x, &a) in policy.iter().enumerate() {
            for (y, &p) in self.row(a, x).iter().enumerate() {
                let identity = if x == y { 1.0 } else { 0.0 };
                system[x + y * n] = identity - self.gamma * p;
            }
        }
        lu.factor();
        values.clear();
        values.extend_from_slice(r);
        if !lu.solve(values) || values.iter().any(|x| !x.is_finite()) {
            return Err(MdpError::Singular);
        }
        Ok(())
    }

    /// `Q(x, a) = r(x) + gamma * sum_y P_a(x, y) v(y)` for any value vector `v`.
    pub fn q_from_values(&self, r: &[f64], v: &[f64]) -> Result<QValues, MdpError> {
        self.check_reward(r)?;
        self.check_reward(v)?;
        Ok(self.q_from_values_unchecked(r, v))
    }

    pub(crate) fn q_from_values_unchecked(&self, r: &[f64], v: &[f64]) -> QValues {
        let mut values = Vec::with_capacity(self.n_states * self.n_actions);
        self.q_into(r, v, &mut values);
        QValues {
            n_states: self.n_states,
            n_actions: self.n_actions,
            values,
        }
    }

    /// `Q(x, a)` for every (state, action) into `q`, row-major.
    #[inline(always)]
    fn q_into(&self, r: &[f64], v: &[f64], q: &mut Vec<f64>) {
        let (n, m) = (self.n_states, self.n_actions);
        q.clear();
        q.resize(n * m, 0.0);
        for x in 0..n {
            for a in 0..m {
                let expected: f64 = self.row(a, x).iter().zip(v).map(|(p, v)| p * v).sum();
                q[x * m + a] = r[x] + self.gamma * expected;
            }
        }
    }

    /// Value iteration from `V = 0` until the sup-norm error bound
    /// `gamma / (1 - gamma) * |V_k+1 - V_k|` is at most `tol`.
    pub fn value_iteration(
        &self,
        r: &[f64],
        tol: f64,
        max_iterations: usize,
    ) -> Result<ValueSolution, MdpError> {
        self.check_reward(r)?;
        if !(tol > 0.0 && tol.is_finite()) {
            return Err(MdpError::Tolerance { tol });
        }
        let n = self.n_states;
        let mut v = vec![0.0; n];
        let mut next = vec![0.0; n];
        for iteration in 1..=max_iterations {
            let q = self.q_from_values_unchecked(r, &v);
            let mut change: f64 = 0.0;
            for x in 0..n {
                next[x] = q.max(x);
                change = change.max((next[x] - v[x]).abs());
            }
            std::mem::swap(&mut v, &mut next);
            // With gamma = 0 one sweep is exact; otherwise use the standard contraction bound.
            let bound = if self.gamma == 0.0 {
                0.0
            } else {
                self.gamma / (1.0 - self.gamma) * change
            };
            if bound <= tol {
                let q = self.q_from_values_unchecked(r, &v);
                let policy = q.greedy_policy();
                return Ok(ValueSolution {
                    values: v,
                    policy,
                    q,
                    iterations: iteration,
                });
            }
        }
        Err(MdpError::NoConvergence {
            method: "value iteration",
            iterations: max_iterations,
        })
    }

    /// Policy iteration with exact evaluation by LU, starting from `init` (warm start) or from
    /// the all-zeros policy. A state's action changes only when another action is better by
    /// more than a small tolerance, so floating-point noise cannot make it cycle.
    pub fn policy_iteration(
        &self,
        r: &[f64],
        init: Option<&[usize]>,
    ) -> Result<PolicySolution, MdpError> {
        let mut policy = match init {
            Some(init) => init.to_vec(),
            None => vec![0; self.n_states],
        };
        let mut workspace = PolicyWorkspace::default();
        let iterations = self.policy_iteration_in(r, &mut policy, &mut workspace)?;
        Ok(PolicySolution {
            policy,
            values: workspace.values,
            q: QValues {
                n_states: self.n_states,
                n_actions: self.n_actions,
                values: workspace.q,
            },
            iterations,
        })
    }

    /// [`Mdp::policy_iteration`] from `policy` (the warm start), in place: `policy` becomes
    /// the optimal one, its values are left in `workspace` ([`PolicyWorkspace::values`]),
    /// and nothing is allocated once the workspace has grown to this MDP's size. Returns
    /// the number of policy evaluations. The same operations in the same order as
    /// [`Mdp::policy_iteration`] (which calls it), so the same bits.
    ///
    /// On x86-64 CPUs with AVX2 the loop is compiled a second time with AVX2 enabled (the
    /// LU's column updates, the system's fill and the solves in wider vectors). Only
    /// element-wise IEEE operations are vectorized (the sums of `q_into` stay scalar, in
    /// order) and nothing is contracted into FMAs, so both builds give the same bits.
    pub fn policy_iteration_in(
        &self,
        r: &[f64],
        policy: &mut [usize],
        workspace: &mut PolicyWorkspace,
    ) -> Result<usize, MdpError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of a
            // `target_feature(enable = "avx2")` function.
            return unsafe { self.policy_iteration_in_avx2(r, policy, workspace) };
        }
        self.policy_iteration_in_portable(r, policy, workspace)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn policy_iteration_in_avx2(
        &self,
        r: &[f64],
        policy: &mut [usize],
        workspace: &mut PolicyWorkspace,
    ) -> Result<usize, MdpError> {
        self.policy_iteration_in_portable(r, policy, workspace)
    }

    #[inline(always)]
    fn policy_iteration_in_portable(
        &self,
        r: &[f64],
        policy: &mut [usize],
        workspace: &mut PolicyWorkspace,
    ) -> Result<usize, MdpError> {
        self.check_reward(r)?;
        self.check_policy(policy)?;
        let tol = improvement_tol(self.gamma, r);
        let PolicyWorkspace { lu, values, q } = workspace;
        for iteration in 1..=MAX_POLICY_ITERATIONS {
            self.evaluate_into(policy, r, lu, values)?;
            self.q_into(r, values, q);
            if !improve_policy(q, self.n_actions, policy, tol) {
                return Ok(iteration);
            }
        }
        Err(MdpError::NoConvergence {
            method: "policy iteration",
            iterations: MAX_POLICY_ITERATIONS,
        })
    }

    /// Optimal Q-values for reward `r` (policy iteration, exact evaluation).
    pub fn q_values(&self, r: &[f64]) -> Result<QValues, MdpError> {
        Ok(self.policy_iteration(r, None)?.q)
    }
}

/// Row `P[action][state]` is a distribution: finite entries >= 0 summing to 1 within
/// [`ROW_SUM_TOL`].
fn check_row(action: usize, state: usize, row: &[f64]) -> Result<(), MdpError> {
    for (next, &value) in row.iter().enumerate() {
        if !value.is_finite() || value < 0.0 {
            return Err(MdpError::Entry {
                action,
                state,
                next,
                value,
            });
        }
    }
    let sum: f64 = row.iter().sum();
    if (sum - 1.0).abs() > ROW_SUM_TOL {
        return Err(MdpError::RowSum { action, state, sum });
    }
    Ok(())
}

/// The margin by which an action must beat the current one for policy improvement to switch:
/// far above rounding error of values of size `max|r| / (1 - gamma)`, far below any real gap.
pub(crate) fn improvement_tol(gamma: f64, r: &[f64]) -> f64 {
    let rmax = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    1e-10 * (1.0 + rmax / (1.0 - gamma))
}

impl QValues {
    /// Wraps row-major (`[state][action]`) values.
    pub fn from_row_major(n_states: usize, n_actions: usize, values: Vec<f64>) -> Option<Self> {
        (values.len() == n_states * n_actions).then_some(Self {
            n_states,
            n_actions,
            values,
        })
    }

    pub fn n_states(&self) -> usize {
        self.n_states
    }

    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    pub fn get(&self, state: usize, action: usize) -> f64 {
        self.values[state * self.n_actions + action]
    }

    /// Q-values of one state, indexed by action.
    pub fn row(&self, state: usize) -> &[f64] {
        let start = state * self.n_actions;
        &self.values[start..start + self.n_actions]
    }

    /// All values, row-major `[state][action]`.
    pub fn as_slice(&self) -> &[f64] {
        &self.values
    }

    /// `max_a Q(x, a)`.
    pub fn max(&self, state: usize) -> f64 {
        self.row(state)
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// In each state, the first action whose value is within [`GREEDY_TIE_TOL`] (relative to
    /// the largest |Q|) of the maximum: ties go to the lowest action index.
    pub fn greedy_policy(&self) -> Vec<usize> {
        let tol = GREEDY_TIE_TOL * (1.0 + self.scale());
        (0..self.n_states)
            .map(|x| {
                let best = self.max(x);
                self.row(x)
                    .iter()
                    .position(|&q| q >= best - tol)
                    .unwrap_or(0)
            })
            .collect()
    }

    /// In each state, every action within `tol` of the maximum (ascending action index).
    pub fn optimal_action_sets(&self, tol: f64) -> Vec<Vec<usize>> {
        (0..self.n_states)
            .map(|x| {
                let best = self.max(x);
                (0..self.n_actions)
                    .filter(|&a| self.get(x, a) >= best - tol)
                    .collect()
            })
            .collect()
    }

    fn scale(&self) -> f64 {
        self.values.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }
}

/// Policy-improvement step on row-major Q-values with `m` actions: switch a state to its
/// best action (lowest index among the best) only if that beats the current action by more
/// than `tol`. Returns whether anything changed.
#[inline(always)]
fn improve_policy(q: &[f64], m: usize, policy: &mut [usize], tol: f64) -> bool {
    let mut changed = false;
    for (row, current) in q.chunks_exact(m).zip(policy.iter_mut()) {
        let best = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if best > row[*current] + tol {
            *current = row.iter().position(|&q| q == best).unwrap_or(*current);
            changed = true;
        }
    }
    changed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 build of policy iteration (what `policy_iteration_in` runs on a CPU with
    /// AVX2) and the portable build give the same policies, values, Q-values and
    /// iteration counts, bit for bit, on random MDPs (dense and sparse rows, warm and cold
    /// starts, discounts up to 0.99).
    #[test]
    fn policy_iteration_builds_agree_bit_for_bit() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(32);
        for case in 0..400 {
            let (n, m) = (1 + case % 23, 1 + case % 7);
            let sparse = case % 2 == 0;
            let p: Vec<Vec<Vec<f64>>> = (0..m)
                .map(|_| {
                    (0..n)
                        .map(|x| {
                            let mut row: Vec<f64> = (0..n)
                                .map(|_| {
                                    if sparse && rng.random::<f64>() < 0.7 {
                                        0.0
                                    } else {
                                        rng.random::<f64>()
                                    }
                                })
                                .collect();
                            row[x] += 1e-3;
                            let sum: f64 = row.iter().sum();
                            row.into_iter().map(|v| v / sum).collect()
                        })
                        .collect()
                })
                .collect();
            let gamma = [0.0, 0.5, 0.9, 0.99][case % 4];
            let mdp = Mdp::new(gamma, p).unwrap();
            let r: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let start: Vec<usize> = (0..n).map(|_| rng.random_range(0..m)).collect();
            let solve = |portable: bool| {
                let (mut policy, mut ws) = (start.clone(), PolicyWorkspace::default());
                let iterations = if portable {
                    mdp.policy_iteration_in_portable(&r, &mut policy, &mut ws)
                } else {
                    mdp.policy_iteration_in(&r, &mut policy, &mut ws)
                }
                .unwrap();
                let bits = |v: &[f64]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                (iterations, policy, bits(&ws.values), bits(&ws.q))
            };
            assert_eq!(solve(true), solve(false), "case {case}");
        }
    }

    #[test]
    fn rejects_bad_rows_naming_action_and_state() {
        let err = Mdp::new(0.9, vec![vec![vec![1.0, 0.0], vec![0.5, 0.4]]]).unwrap_err();
        assert_eq!(
            err,
            MdpError::RowSum {
                action: 0,
                state: 1,
                sum: 0.9
            }
        );
        assert!(err.to_string().contains("P[action 0][state 1] sums to 0.9"));
        let err = Mdp::new(0.9, vec![vec![vec![1.0, 0.0], vec![1.5, -0.5]]]).unwrap_err();
        assert!(matches!(
            err,
            MdpError::Entry {
                action: 0,
                state: 1,
                next: 1,
                ..
            }
        ));
        let err = Mdp::new(
            0.9,
            vec![vec![vec![1.0, 0.0], vec![0.0, 1.0]], vec![vec![1.0, 0.0]]],
        )
        .unwrap_err();
        assert!(matches!(err, MdpError::RowCount { action: 1, .. }));
        let err = Mdp::new(1.0, vec![vec![vec![1.0]]]).unwrap_err();
        assert_eq!(err, MdpError::Gamma { gamma: 1.0 });
        assert!(matches!(
            Mdp::new(0.5, vec![]).unwrap_err(),
            MdpError::Empty { .. }
        ));
    }

    #[test]
    fn accepts_rows_within_tolerance() {
        let p = vec![vec![vec![0.5, 0.5 + 5e-10], vec![0.0, 1.0]]];
        assert!(Mdp::new(0.9, p).is_ok());
    }

    /// One absorbing state: V = r / (1 - gamma).
    #[test]
    fn single_absorbing_state() {
        let mdp = Mdp::new(0.9, vec![vec![vec![1.0]], vec![vec![1.0]]]).unwrap();
        let sol = mdp.policy_iteration(&[2.0], None).unwrap();
        assert!((sol.values[0] - 20.0).abs() < 1e-12);
        assert!((sol.q.get(0, 1) - 20.0).abs() < 1e-12);
        let vi = mdp.value_iteration(&[2.0], 1e-10, 10_000).unwrap();
        assert!((vi.values[0] - 20.0).abs() < 1e-9);
    }

    /// Two states; action 0 stays, action 1 moves to the other state. With r = (0, 1) the
    /// optimum is: from 0 move (then stay), from 1 stay. By hand: V(1) = 1 / (1 - g),
    /// V(0) = 0 + g V(1); Q(0, stay) = g V(0), Q(1, move) = 1 + g V(0).
    #[test]
    fn two_state_switch_by_hand() {
        let g = 0.8;
        let stay = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let mv = vec![vec![0.0, 1.0], vec![1.0, 0.0]];
        let mdp = Mdp::new(g, vec![stay, mv]).unwrap();
        let sol = mdp.policy_iteration(&[0.0, 1.0], None).unwrap();
        let v1 = 1.0 / (1.0 - g);
        let v0 = g * v1;
        assert_eq!(sol.policy, vec![1, 0]);
        assert!((sol.values[0] - v0).abs() < 1e-12);
        assert!((sol.values[1] - v1).abs() < 1e-12);
        assert!((sol.q.get(0, 0) - g * v0).abs() < 1e-12);
        assert!((sol.q.get(1, 1) - (1.0 + g * v0)).abs() < 1e-12);
    }

    /// A stochastic action: from state 0, "risky" reaches the good absorbing state 1 with
    /// probability 0.6 and the bad absorbing state 2 otherwise; "safe" stays in 0.
    /// r = (0, 1, -1), g = 0.5: V(1) = 2, V(2) = -2, Q(0, risky) = 0.5 (0.6*2 - 0.4*2) = 0.2,
    /// Q(0, safe) = 0.5 V(0) and V(0) = 0.2, so Q(0, safe) = 0.1.
    #[test]
    fn stochastic_choice_by_hand() {
        let safe = vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ];
        let risky = vec![
            vec![0.0, 0.6, 0.4],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ];
        let mdp = Mdp::new(0.5, vec![safe, risky]).unwrap();
        let q = mdp.q_values(&[0.0, 1.0, -1.0]).unwrap();
        assert!((q.get(0, 1) - 0.2).abs() < 1e-12);
        assert!((q.get(0, 0) - 0.1).abs() < 1e-12);
        assert!((q.get(1, 0) - 2.0).abs() < 1e-12);
        assert!((q.get(2, 1) + 2.0).abs() < 1e-12);
        assert_eq!(q.greedy_policy(), vec![1, 0, 0]);
        assert_eq!(
            q.optimal_action_sets(1e-9),
            vec![vec![1], vec![0, 1], vec![0, 1]]
        );
    }

    #[test]
    fn greedy_breaks_near_ties_by_first_index() {
        let q = QValues::from_row_major(2, 3, vec![1.0, 1.0 + 1e-14, 0.0, 0.0, 2.0, 2.0]).unwrap();
        assert_eq!(q.greedy_policy(), vec![0, 1]);
        assert_eq!(q.optimal_action_sets(1e-6), vec![vec![0, 1], vec![1, 2]]);
    }

    #[test]
    fn reward_and_policy_are_validated() {
        let mdp = Mdp::new(0.5, vec![vec![vec![1.0]]]).unwrap();
        assert!(matches!(
            mdp.policy_iteration(&[1.0, 2.0], None),
            Err(MdpError::RewardLength { .. })
        ));
        assert!(matches!(
            mdp.policy_values(&[3], &[1.0]),
            Err(MdpError::PolicyAction { action: 3, .. })
        ));
        assert!(matches!(
            mdp.q_values(&[f64::NAN]),
            Err(MdpError::RewardNotFinite { state: 0, .. })
        ));
    }
}

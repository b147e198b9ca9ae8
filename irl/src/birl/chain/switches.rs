//! The rare expensive step: some action beats the policy under the proposed reward, so
//! policy iteration finds the new optimal policy. While few states switch, each candidate
//! is evaluated by the Woodbury identity against the cached M (the needed rows of
//! `gamma (P_new - P_old) M` are differences of G entries), touching only the rows that
//! reach a switched state; otherwise warm-started policy iteration by LU.

use super::numeric::{add_scaled_relative, any_above, relative_to, solve_small};
use super::pattern::{for_each_bit, set_bits};
use super::{Chain, Change, MAX_SWITCHES, Pending};
use crate::birl::settings::BirlError;

/// Policy-iteration rounds tried with low-rank evaluations before falling back to LU.
const MAX_LOW_RANK_ROUNDS: usize = 8;

impl<const M: usize> Chain<'_, M> {
    /// Some action beats the policy under the proposed reward (the proposal's rows are in
    /// `cand`): find the new optimal policy and the likelihood change under it.
    #[inline(always)]
    pub(super) fn evaluate_new_policy(
        &mut self,
        i: usize,
        k_new: i32,
    ) -> Result<(Pending, Change), BirlError> {
        self.stats.policy_solves += 1;
        let (n, (m, mp)) = (self.n, self.dims());
        self.r_new.copy_from_slice(&self.r);
        self.r_new[i] = self.grid.value(k_new);
        self.pi_new.copy_from_slice(&self.cur.pi);
        // Only the proposal's rows moved, so only they can have a better action.
        self.switched.clear();
        for (cand, &x) in self.cand.chunks_exact(mp).zip(self.pattern.rows(i)) {
            if improve_row(&cand[..m], &mut self.pi_new[x], self.tol) {
                self.switched.push(x);
            }
        }
        self.affected.copy_from_slice(self.pattern.row_bits(i));
        let low_rank = self.evaluate_switches(i);
        if !low_rank {
            let sol = self.mdp.policy_iteration(&self.r_new, Some(&self.pi_new))?;
            self.pi_new.copy_from_slice(&sol.policy);
            for x in 0..n {
                let row = sol.q.row(x);
                let base = row[self.pi_new[x]];
                for (rel, q) in self.rel_new[x * mp..x * mp + m].iter_mut().zip(row) {
                    *rel = q - base;
                }
            }
            self.affected.fill(0);
            for x in 0..n {
                self.affected[x / 64] |= 1 << (x % 64);
            }
        }
        // The affected demonstrated states in ascending order (the order of j), from the
        // set bits of `affected & demo.bits`: a test per demonstrated state was a
        // mispredicted branch about every other policy solve.
        self.changed.clear();
        let rel_new = std::mem::take(&mut self.rel_new);
        for w in 0..self.affected.len() {
            let mut bits = self.affected[w] & self.demo.bits[w];
            while bits != 0 {
                let x = 64 * w + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                if let Some(j) = self.demo.index[x] {
                    self.stage_demo(j, &rel_new[x * mp..(x + 1) * mp]);
                }
            }
        }
        self.rel_new = rel_new;
        let change = self.likelihood_change();
        Ok((
            Pending::NewPolicy {
                i,
                k_new,
                low_rank,
                delta_ll: change.delta,
            },
            change,
        ))
    }

    /// Policy iteration from `pi_new` (pi improved once; `switched` lists where they differ)
    /// under `r_new`, evaluating each policy by the Woodbury identity against the cached M:
    /// `V_new = V + M E K^-1 W r_new` with `W = gamma D^T M` (D the changed rows of P) and
    /// `K = I - W E`, hence `Q_new(x, a) = Q(x, a) + sum_l s_l G[x_l][x][a]` with
    /// `s = K^-1 W r_new`; `G[x_l][x]` is non-zero only in the rows x that reach x_l.
    /// Leaves the optimal policy's relative Q-values in `rel_new` on the rows `affected`
    /// marks (every other row equals `rel`'s and is not written) and returns true, or
    /// returns false when too many states switch (the caller then uses LU).
    #[inline(always)]
    fn evaluate_switches(&mut self, i: usize) -> bool {
        for _ in 0..MAX_LOW_RANK_ROUNDS {
            let k = self.switched.len();
            if k == 0 || k > MAX_SWITCHES || !self.solve_switches() {
                return false;
            }
            for &x in &self.switched {
                self.affected[x / 64] |= 1 << (x % 64);
                for (a, &b) in self.affected.iter_mut().zip(self.pattern.row_bits(x)) {
                    *a |= b;
                }
            }
            if !self.low_rank_values(i) {
                self.mask_coefficients();
                return true;
            }
            // Another round of policy improvement, still measured against the cached pi.
            let (m, mp) = self.dims();
            self.switched.clear();
            let (rel_new, pi_new, cur_pi) = (&self.rel_new, &mut self.pi_new, &self.cur.pi);
            let (switched, tol) = (&mut self.switched, self.tol);
            for_each_bit(&self.affected, |x| {
                let row = &rel_new[x * mp..x * mp + m];
                let best = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if best > row[pi_new[x]] + tol {
                    pi_new[x] = row.iter().position(|&v| v == best).unwrap_or(pi_new[x]);
                }
                if pi_new[x] != cur_pi[x] {
                    switched.push(x);
                }
            });
        }
        false
    }

    /// Fills the small system for the states `switched` and solves it: `lr_rhs` then holds
    /// `[s | Wt]` per switched state. Returns false if the system is singular.
    #[inline(always)]
    fn solve_switches(&mut self) -> bool {
        let n = self.n;
        let k = self.switched.len();
        let stride = n + 1;
        for (l, &x) in self.switched.iter().enumerate() {
            // gamma W_l = gamma (P_new(x) - P_old(x))^T M is a difference of two entries
            // of G per coordinate: no O(|S|^2) product needed.
            let w = &mut self.lr_w[l * n..(l + 1) * n];
            let (new, old) = (self.pi_new[x], self.cur.pi[x]);
            // Row x of G[i] is stored only for the i that x reaches; elsewhere it is zeros,
            // whose difference is +0.0, as the fill writes.
            w.fill(0.0);
            for i in set_bits(self.pattern.reached_from(x)) {
                let row = self.cur.g_row::<M>(i, x, &self.pattern);
                w[i] = row[new] - row[old];
            }
            for (l2, &x2) in self.switched.iter().enumerate() {
                let identity = if l == l2 { 1.0 } else { 0.0 };
                self.lr_k[l * k + l2] = identity - w[x2];
            }
            let rhs = &mut self.lr_rhs[l * stride..(l + 1) * stride];
            rhs[0] = w.iter().zip(&self.r_new).map(|(a, b)| a * b).sum();
            rhs[1..].copy_from_slice(w);
        }
        solve_small(
            k,
            &mut self.lr_k[..k * k],
            &mut self.lr_rhs[..k * stride],
            stride,
        )
    }

    /// `rel_new` on the affected rows for the policy `pi_new`, from the proposal's values
    /// (its rows in `cand` after a move along coordinate `i`, `rel` elsewhere) and the solved
    /// low-rank system; returns whether some action still beats it.
    #[inline(always)]
    fn low_rank_values(&mut self, i: usize) -> bool {
        let ((m, mp), stride) = (self.dims(), self.n + 1);
        let tol = self.tol;
        let mut improvable = false;
        let (rel_new, rel, moved, pi_new) =
            (&mut self.rel_new, &self.rel, &self.cand, &self.pi_new);
        let (switched, pattern, cur, lr_rhs) =
            (&self.switched, &self.pattern, &self.cur, &self.lr_rhs);
        let first = pattern.rows_offset(i);
        // An iterator rather than `for_each_bit`: its closure was compiled out of line,
        // without the AVX2 of the sampler loop it is called from.
        for y in set_bits(&self.affected) {
            let b = pi_new[y];
            let out = &mut rel_new[y * mp..(y + 1) * mp];
            // The proposal's row if it moved y (its position among `rows(i)`), else rel's.
            let cand = match pattern.slot(i, y) {
                Some(s) => &moved[(s - first) * mp..(s - first + 1) * mp],
                None => &rel[y * mp..(y + 1) * mp],
            };
            relative_to(out, cand, b);
            for (l, &x) in switched.iter().enumerate() {
                // G[x_l][y] is 0 unless y reaches x_l: adding s * 0 would change nothing.
                if pattern.has_row(x, y) {
                    let s = lr_rhs[l * stride];
                    add_scaled_relative(out, s, cur.g_row::<M>(x, y, pattern), b);
                }
            }
            // The real lanes as before, element by element; the padding back to 0 (which
            // is never above the positive tol).
            out[m..].fill(0.0);
            improvable |= any_above(out, tol);
        }
        improvable
    }

    /// Sets the coefficients `Wt[l][i]` that are 0 in exact arithmetic (x_l cannot reach i)
    /// to exactly 0, so the cache derived from them keeps its pattern.
    #[inline(always)]
    fn mask_coefficients(&mut self) {
        let stride = self.n + 1;
        for (l, &x) in self.switched.iter().enumerate() {
            let wt = &mut self.lr_rhs[l * stride + 1..(l + 1) * stride];
            // Bit i of the word for i's block of 64: `has_row(i, x)`, read along x's row of
            // the reachability bits rather than one word of another row per i.
            for (block, &bits) in wt.chunks_mut(64).zip(self.pattern.reached_from(x)) {
                for (b, w) in block.iter_mut().enumerate() {
                    *w = if (bits >> b) & 1 != 0 { *w } else { 0.0 };
                }
            }
        }
    }
}

/// Policy improvement of one row of values relative to the current action: the first index
/// of the maximum (strict comparisons) replaces `current` if it is better by more than
/// `tol`. Returns whether it switched.
#[inline(always)]
fn improve_row(row: &[f64], current: &mut usize, tol: f64) -> bool {
    let best = first_argmax(row);
    if row[best] > row[*current] + tol {
        *current = best;
        return true;
    }
    false
}

/// The first index of the maximum under strict comparisons, what
/// `best = if row[a] > row[best] { a } else { best }` over `a` in order finds, without a
/// branch per entry for rows of at most 64 (the comparisons of Q-values are unpredictable,
/// and the branches were the policy path's most mispredicted): the running maximum by the
/// same comparisons (a `max` instruction), so it ends as that entry's value, and then the
/// first index holding a value equal to it, from a mask of equal entries. No earlier entry
/// equals it (the maximum only rose past them by a strict comparison, and `+0 > -0` is
/// false), so that index is the loop's. A NaN maximum (no entry equals it) takes the loop.
#[inline(always)]
fn first_argmax(row: &[f64]) -> usize {
    if row.len() <= 64 {
        let mut max = row[0];
        for &v in &row[1..] {
            max = if v > max { v } else { max };
        }
        let mut equal = 0u64;
        for (a, &v) in row.iter().enumerate() {
            equal |= u64::from(v == max) << a;
        }
        if equal != 0 {
            return equal.trailing_zeros() as usize;
        }
    }
    let mut best = 0;
    for a in 1..row.len() {
        best = if row[a] > row[best] { a } else { best };
    }
    best
}

#[cfg(test)]
mod tests {
    use super::first_argmax;

    /// The loop `first_argmax` replaces.
    fn sequential(row: &[f64]) -> usize {
        let mut best = 0;
        for a in 1..row.len() {
            best = if row[a] > row[best] { a } else { best };
        }
        best
    }

    /// Ties, signed zeros, NaN anywhere and rows longer than the mask: the same index.
    #[test]
    fn first_argmax_is_the_sequential_loops_index() {
        let values = [0.0, -0.0, 1.0, -1.0, 1.0, f64::NAN, 3.5, 3.5, -2.0, 0.0];
        for len in 1..=values.len() {
            for shift in 0..values.len() {
                let row: Vec<f64> = (0..len)
                    .map(|a| values[(a * 3 + shift) % values.len()])
                    .collect();
                assert_eq!(first_argmax(&row), sequential(&row), "{row:?}");
            }
        }
        let long: Vec<f64> = (0..70).map(|a| f64::from((a * 37) % 11)).collect();
        assert_eq!(first_argmax(&long), sequential(&long));
        let nan_first = [f64::NAN, 1.0, 2.0];
        assert_eq!(first_argmax(&nan_first), 0);
    }
}

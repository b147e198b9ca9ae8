//! A dense LU factorisation with partial pivoting on a reusable, flat, column-major buffer:
//! policy evaluation solves one small system per policy-iteration step (thousands per
//! experimentation run), and nalgebra's `DMatrix::lu` allocates the matrix, the permutation
//! and the right-hand side anew for each.
//!
//! The floating-point operations and their order are nalgebra 0.35's (`LU::new`,
//! `gauss_step`, `gauss_step_swap`, `LU::solve_mut`, `Matrix::axpy`, `icamax`), so the
//! factors and solutions are the same bits: the pivot is the first row of largest |entry|
//! in the column, a column without a non-zero entry is skipped, the multipliers are scaled
//! by the reciprocal of the pivot (not divided by it), and every update is
//! `y = (-c · x) · 1 + 1 · y`, written here as `y += -c · x` (multiplying by one is exact
//! and IEEE addition is commutative).
//! The test module checks bit-equality against nalgebra on random systems.

/// `A = P⁻¹ L U` of a square matrix, factored in place (L below the diagonal with a unit
/// diagonal, U on and above it), and the row swaps in the order they were made.
#[derive(Debug, Clone, Default)]
pub(crate) struct Lu {
    n: usize,
    /// Column-major: entry (row i, column j) at `i + j * n`.
    a: Vec<f64>,
    swaps: Vec<(usize, usize)>,
}

impl Lu {
    /// The `n × n` buffer to write the matrix into (column-major; old contents are garbage).
    pub(crate) fn matrix_mut(&mut self, n: usize) -> &mut [f64] {
        self.n = n;
        self.a.resize(n * n, 0.0);
        &mut self.a
    }

    /// Factors the matrix written through [`Lu::matrix_mut`] in place.
    #[inline(always)]
    pub(crate) fn factor(&mut self) {
        let n = self.n;
        let a = &mut self.a[..n * n];
        self.swaps.clear();
        for i in 0..n {
            let piv = i + first_largest_magnitude(&a[i * n + i..(i + 1) * n]);
            let diag = a[piv + i * n];
            if diag == 0.0 {
                // No non-zero entry on or below the diagonal in this column.
                continue;
            }
            let swapped = piv != i;
            if swapped {
                self.swaps.push((i, piv));
                for j in 0..=i {
                    a.swap(i + j * n, piv + j * n);
                }
            }
            let inv_diag = 1.0 / diag;
            a[i * n + i + 1..(i + 1) * n]
                .iter_mut()
                .for_each(|l| *l *= inv_diag);
            let (left, right) = a.split_at_mut((i + 1) * n);
            let multipliers = &left[i * n + i + 1..];
            for column in right.chunks_exact_mut(n) {
                if swapped {
                    column.swap(i, piv);
                }
                let f = -column[i];
                for (y, &l) in column[i + 1..].iter_mut().zip(multipliers) {
                    *y += f * l;
                }
            }
        }
    }

    /// Solves `A x = b` in place (`b` becomes x); false if U has a zero on its diagonal
    /// (then `b` holds garbage).
    #[inline(always)]
    pub(crate) fn solve(&self, b: &mut [f64]) -> bool {
        let n = self.n;
        let a = &self.a[..n * n];
        for &(i, j) in &self.swaps {
            b.swap(i, j);
        }
        for i in 0..n.saturating_sub(1) {
            // nalgebra divides by the unit diagonal; x / 1 is x.
            let coeff = b[i];
            let column = &a[i * n + i + 1..(i + 1) * n];
            for (y, &l) in b[i + 1..].iter_mut().zip(column) {
                *y += -coeff * l;
            }
        }
        for i in (0..n).rev() {
            let diag = a[i + i * n];
            if diag == 0.0 {
                return false;
            }
            let coeff = b[i] / diag;
            b[i] = coeff;
            let column = &a[i * n..i * n + i];
            for (y, &u) in b[..i].iter_mut().zip(column) {
                *y += -coeff * u;
            }
        }
        true
    }
}

/// Index of the first entry of largest |value| (nalgebra's `icamax`: a NaN never wins).
#[inline(always)]
fn first_largest_magnitude(column: &[f64]) -> usize {
    let mut best = column[0].abs();
    let mut at = 0;
    for (k, v) in column.iter().enumerate().skip(1) {
        let v = v.abs();
        if v > best {
            best = v;
            at = k;
        }
    }
    at
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Solves with nalgebra and with [`Lu`]; both answers, bit for bit (None: singular).
    fn both(n: usize, column_major: &[f64], b: &[f64]) -> (Option<Vec<u64>>, Option<Vec<u64>>) {
        let m = DMatrix::from_column_slice(n, n, column_major);
        let theirs = m
            .lu()
            .solve(&DVector::from_column_slice(b))
            .map(|x| x.iter().map(|v| v.to_bits()).collect());
        let mut lu = Lu::default();
        lu.matrix_mut(n).copy_from_slice(column_major);
        lu.factor();
        let mut x = b.to_vec();
        let ours = lu
            .solve(&mut x)
            .then(|| x.iter().map(|v| v.to_bits()).collect());
        (theirs, ours)
    }

    /// Random dense systems (any pivoting), policy-evaluation systems `I - γ P` with
    /// stochastic rows and exact zeros (as the count model's), and singular ones with zero
    /// columns and repeated rows: the same bits as nalgebra's LU, or singular for both.
    #[test]
    fn solutions_are_nalgebras_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(30);
        let mut singular = 0;
        for case in 0..6000 {
            let n = 1 + case % 23;
            let mut a: Vec<f64> = match case % 3 {
                0 => (0..n * n).map(|_| rng.random_range(-10.0..10.0)).collect(),
                1 => {
                    let gamma: f64 = rng.random_range(0.0..0.999);
                    let mut a = vec![0.0; n * n];
                    for x in 0..n {
                        let row: Vec<f64> = (0..n)
                            .map(|_| {
                                if rng.random::<f64>() < 0.6 {
                                    0.0
                                } else {
                                    rng.random()
                                }
                            })
                            .collect();
                        let s: f64 = row.iter().sum::<f64>().max(f64::MIN_POSITIVE);
                        for y in 0..n {
                            let identity = if x == y { 1.0 } else { 0.0 };
                            a[x + y * n] = identity - gamma * (row[y] / s);
                        }
                    }
                    a
                }
                _ => (0..n * n)
                    .map(|_| f64::from(rng.random_range(-2i32..3)))
                    .collect(),
            };
            if case % 7 == 0 && n > 1 {
                let j = rng.random_range(0..n);
                a[j * n..(j + 1) * n].iter_mut().for_each(|v| *v = 0.0);
            }
            let b: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
            let (theirs, ours) = both(n, &a, &b);
            assert_eq!(theirs, ours, "case {case}, n = {n}");
            singular += usize::from(theirs.is_none());
        }
        assert!(
            singular > 100,
            "the singular branch was exercised: {singular}"
        );
    }

    /// Reuse: a buffer factored for one size and then another gives what a fresh one gives.
    #[test]
    fn a_reused_buffer_forgets_the_previous_system() {
        let mut lu = Lu::default();
        lu.matrix_mut(3)
            .copy_from_slice(&[0.0, 2.0, 1.0, 1.0, 0.0, 3.0, 4.0, 1.0, 0.0]);
        lu.factor();
        let mut x = vec![1.0, 2.0, 3.0];
        assert!(lu.solve(&mut x));
        lu.matrix_mut(2).copy_from_slice(&[2.0, 0.0, 0.0, 4.0]);
        lu.factor();
        let mut y = vec![1.0, 1.0];
        assert!(lu.solve(&mut y));
        assert_eq!(y, vec![0.5, 0.25]);
    }
}

//! Where the sampler's caches can be non-zero, from the MDP's transition graph alone.
//!
//! `M = (I - gamma P_pi)^-1` has `M[y][i] != 0` only if state i can be reached from y (in zero
//! or more steps), and the sensitivity `G[i][x][a] = gamma (P_a M)[x][i]` only if i can be
//! reached from x in one or more steps. Reachability under a policy implies reachability
//! under some actions, so the pattern computed over all actions holds for every policy. On
//! the paper's recycling MDP a coordinate reaches about 4 of the 17 rows (an action changes
//! one slot, and slots only empty), so a proposal touches a quarter of what a dense loop
//! would; on a dense MDP every row is in every pattern and nothing changes.
//!
//! The caches keep every entry outside the pattern exactly 0 (the LU inverse is masked,
//! and a low-rank update adds only products of in-pattern entries), so skipping those
//! entries gives the same bits as visiting them.

/// Sentinel in [`Pattern::rows_demo`] for a row that is not a demonstrated state.
pub(super) const NO_DEMO: u32 = u32::MAX;

/// Reachability sets, as ascending lists and as bitsets.
#[derive(Debug, Clone)]
pub(super) struct Pattern {
    n: usize,
    words: usize,
    /// CSR offsets into `rows_x` / `rows_demo`, one range per coordinate i.
    row_start: Vec<usize>,
    /// The states x from which i is reachable in one or more steps, ascending.
    rows_x: Vec<usize>,
    /// For each entry of `rows_x`: its index among the demonstrated states, or [`NO_DEMO`].
    rows_demo: Vec<u32>,
    /// `rows_x` of coordinate i as a bitset (`words` words per coordinate).
    row_bits: Vec<u64>,
    /// `reach_bits[x]`: the states reachable from x in one or more steps.
    reach_bits: Vec<u64>,
    /// `slot[i * n + x]`: the position of x in the whole `rows_x` (coordinate i's range),
    /// or [`NO_SLOT`] if x is not among `rows(i)`.
    slot: Vec<u32>,
}

/// Sentinel in `Pattern::slot` for a row outside the pattern.
const NO_SLOT: u32 = u32::MAX;

impl Pattern {
    /// The pattern of the MDP whose transition rows `row(a, x)` are given; `demo_index[x]`
    /// names the demonstrated states.
    pub fn new<'p>(
        n: usize,
        m: usize,
        row: impl Fn(usize, usize) -> &'p [f64],
        demo_index: &[Option<usize>],
    ) -> Self {
        let words = n.div_ceil(64);
        // One-step successors under any action, then the transitive closure (Warshall on
        // bitsets: after round k, paths through intermediate states < k are included).
        let mut reach = vec![0u64; n * words];
        for x in 0..n {
            for a in 0..m {
                for (y, &p) in row(a, x).iter().enumerate() {
                    if p != 0.0 {
                        reach[x * words + y / 64] |= 1 << (y % 64);
                    }
                }
            }
        }
        for k in 0..n {
            let (kw, kb) = (k / 64, 1u64 << (k % 64));
            for x in 0..n {
                if reach[x * words + kw] & kb != 0 {
                    for w in 0..words {
                        reach[x * words + w] |= reach[k * words + w];
                    }
                }
            }
        }
        let mut row_start = Vec::with_capacity(n + 1);
        let (mut rows_x, mut rows_demo) = (Vec::new(), Vec::new());
        let mut row_bits = vec![0u64; n * words];
        let mut slot = vec![NO_SLOT; n * n];
        row_start.push(0);
        for i in 0..n {
            let (iw, ib) = (i / 64, 1u64 << (i % 64));
            for x in 0..n {
                if reach[x * words + iw] & ib != 0 {
                    slot[i * n + x] = rows_x.len() as u32;
                    rows_x.push(x);
                    rows_demo.push(demo_index[x].map_or(NO_DEMO, |j| j as u32));
                    row_bits[i * words + x / 64] |= 1 << (x % 64);
                }
            }
            row_start.push(rows_x.len());
        }
        Self {
            n,
            words,
            row_start,
            rows_x,
            rows_demo,
            row_bits,
            reach_bits: reach,
            slot,
        }
    }

    /// Number of u64 words of one bitset over the states.
    pub fn words(&self) -> usize {
        self.words
    }

    /// The offset of coordinate i's rows in a compact per-coordinate layout.
    #[inline(always)]
    pub fn rows_offset(&self, i: usize) -> usize {
        self.row_start[i]
    }

    /// Total number of (coordinate, row) pairs in the pattern.
    #[inline(always)]
    pub fn total_rows(&self) -> usize {
        self.rows_x.len()
    }

    /// The states from which i is reachable in one or more steps, ascending: the rows
    /// where `G[i]` may be non-zero.
    #[inline(always)]
    pub fn rows(&self, i: usize) -> &[usize] {
        &self.rows_x[self.row_start[i]..self.row_start[i + 1]]
    }

    /// For each of [`Self::rows`]`(i)`: its demonstrated-state index, or [`NO_DEMO`].
    #[inline(always)]
    pub fn rows_demo(&self, i: usize) -> &[u32] {
        &self.rows_demo[self.row_start[i]..self.row_start[i + 1]]
    }

    /// [`Self::rows_offset`], [`Self::rows`] and [`Self::rows_demo`] of coordinate i,
    /// without bounds tests (the sampler's hot path reads them at every step).
    ///
    /// # Safety
    ///
    /// `i < n`.
    #[inline(always)]
    pub unsafe fn coordinate(&self, i: usize) -> (usize, &[usize], &[u32]) {
        debug_assert!(i < self.n);
        // SAFETY: `row_start` has n + 1 ascending entries, the last `rows_x.len()` (which
        // `rows_demo` shares), as `new` builds them, and the caller guarantees i < n.
        unsafe {
            let (first, end) = (
                *self.row_start.get_unchecked(i),
                *self.row_start.get_unchecked(i + 1),
            );
            (
                first,
                self.rows_x.get_unchecked(first..end),
                self.rows_demo.get_unchecked(first..end),
            )
        }
    }

    /// [`Self::rows`]`(i)` as a bitset.
    #[inline(always)]
    pub fn row_bits(&self, i: usize) -> &[u64] {
        &self.row_bits[i * self.words..(i + 1) * self.words]
    }

    /// Whether `G[i][x]` may be non-zero (x reaches i in one or more steps).
    #[inline(always)]
    pub fn has_row(&self, i: usize, x: usize) -> bool {
        self.row_bits[i * self.words + x / 64] & (1 << (x % 64)) != 0
    }

    /// The position of row x of coordinate i in the compact layout (all coordinates' rows in
    /// the order of [`Self::rows`]), if `G[i][x]` may be non-zero.
    #[inline(always)]
    pub fn slot(&self, i: usize, x: usize) -> Option<usize> {
        let s = self.slot[i * self.n + x];
        (s != NO_SLOT).then_some(s as usize)
    }

    /// The states x reaches in one or more steps, as a bitset: bit i is
    /// [`Self::has_row`]`(i, x)`.
    #[inline(always)]
    pub fn reached_from(&self, x: usize) -> &[u64] {
        &self.reach_bits[x * self.words..(x + 1) * self.words]
    }

    /// Whether `M[y][i]` may be non-zero (y reaches i in zero or more steps).
    #[inline(always)]
    pub fn reaches(&self, y: usize, i: usize) -> bool {
        y == i || self.reach_bits[y * self.words + i / 64] & (1 << (i % 64)) != 0
    }

    /// Calls `f` for every state y with `M[y][x]` possibly non-zero (y reaches x in zero or
    /// more steps), ascending.
    #[inline(always)]
    pub fn for_each_reaching(&self, x: usize, mut f: impl FnMut(usize)) {
        for y in 0..self.n {
            if self.reaches(y, x) {
                f(y);
            }
        }
    }
}

/// The set bits of `bits`, ascending (like [`for_each_bit`], as an iterator, so a loop body
/// stays in the function that runs it instead of becoming a closure the compiler may put out
/// of line).
#[inline(always)]
pub(super) fn set_bits(bits: &[u64]) -> SetBits<'_> {
    SetBits {
        words: bits,
        next: 0,
        base: 0,
        rest: 0,
    }
}

/// The iterator of [`set_bits`].
pub(super) struct SetBits<'b> {
    words: &'b [u64],
    /// Index of the next word to start.
    next: usize,
    /// Bit index of the first bit of the current word.
    base: usize,
    /// The bits of the current word not yet returned.
    rest: u64,
}

impl Iterator for SetBits<'_> {
    type Item = usize;

    #[inline(always)]
    fn next(&mut self) -> Option<usize> {
        while self.rest == 0 {
            self.rest = *self.words.get(self.next)?;
            self.base = 64 * self.next;
            self.next += 1;
        }
        let b = self.rest.trailing_zeros() as usize;
        self.rest &= self.rest - 1;
        Some(self.base + b)
    }
}

/// Calls `f` for every set bit of `bits`, ascending.
#[inline(always)]
pub(super) fn for_each_bit(bits: &[u64], mut f: impl FnMut(usize)) {
    for (w, &word) in bits.iter().enumerate() {
        let mut rest = word;
        while rest != 0 {
            let b = rest.trailing_zeros() as usize;
            f(w * 64 + b);
            rest &= rest - 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{NO_DEMO, Pattern, for_each_bit, set_bits};

    /// A chain 0 -> 1 -> 2 with 2 absorbing, and 3 isolated with a self-loop.
    #[test]
    fn reachability_of_a_chain() {
        let rows: Vec<Vec<f64>> = vec![
            vec![0.0, 1.0, 0.0, 0.0],
            vec![0.0, 0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0, 0.0],
            vec![0.0, 0.0, 0.0, 1.0],
        ];
        let demo = [Some(0), None, Some(1), None];
        let p = Pattern::new(4, 1, |_, x| &rows[x], &demo);
        assert_eq!(p.rows(0), &[] as &[usize]);
        assert_eq!(p.rows(1), &[0]);
        assert_eq!(p.rows(2), &[0, 1, 2]);
        assert_eq!(p.rows_demo(2), &[0, NO_DEMO, 1]);
        assert_eq!(p.rows(3), &[3]);
        assert!(p.reaches(0, 0) && p.reaches(0, 2) && !p.reaches(2, 0) && !p.reaches(3, 2));
        assert!(p.has_row(2, 2) && !p.has_row(0, 0));
        let mut reaching = Vec::new();
        p.for_each_reaching(2, |y| reaching.push(y));
        assert_eq!(reaching, vec![0, 1, 2]);
        assert_eq!(p.total_rows(), 5);
        assert_eq!(
            (p.slot(1, 0), p.slot(2, 1), p.slot(3, 3)),
            (Some(0), Some(2), Some(4))
        );
        assert_eq!((p.slot(0, 0), p.slot(1, 1)), (None, None));
    }

    #[test]
    fn bits_in_order() {
        let mut seen = Vec::new();
        for_each_bit(&[0b1010, 1 << 63, 1], |b| seen.push(b));
        assert_eq!(seen, vec![1, 3, 127, 128]);
        let iterated: Vec<usize> = set_bits(&[0b1010, 0, 1 << 63, 1]).collect();
        assert_eq!(iterated, vec![1, 3, 191, 192]);
        assert_eq!(set_bits(&[0, 0]).count(), 0);
    }
}

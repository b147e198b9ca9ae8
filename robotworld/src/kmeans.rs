//! Exact one-dimensional k-means: the partition of a set of numbers into `k` clusters with
//! the least within-cluster sum of squares, found by dynamic programming (the approach of
//! Wang & Song's Ckmeans.1d.dp) instead of Lloyd iterations from a random start.
//!
//! In one dimension an optimal clustering is a split of the sorted values into `k` contiguous
//! runs, so `D[m][j] = min_i D[m-1][i] + cost(i, j)` over prefixes of the sorted data gives
//! the optimum. The best split point is monotone in `j`, so each layer is solved by divide and
//! conquer in `O(n log n)`; the whole fit is `O(k n log n)` after an `O(n log n)` sort. The
//! result is deterministic without any RNG (ties go to the earliest split), which is nicer
//! than a seeded k-means++ and, unlike Lloyd's algorithm, never stops in a local optimum.

/// Why a clustering could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KMeansError {
    #[error("k-means needs k >= 1 clusters, got 0")]
    ZeroClusters,
    #[error("k-means with k = {k} needs at least {k} distinct values, found {distinct}")]
    TooFewDistinct { k: usize, distinct: usize },
    #[error("k-means input holds a non-finite value ({value}); every value must be a number")]
    NonFinite { value: f64 },
}

/// An optimal 1-D clustering.
#[derive(Debug, Clone, PartialEq)]
pub struct KMeans1d {
    /// Cluster means in ascending order.
    pub centroids: Vec<f64>,
    /// Number of values in each cluster, in centroid order.
    pub sizes: Vec<usize>,
    /// Within-cluster sum of squared distances of the optimum.
    pub sse: f64,
}

/// Prefix sums of the (centred) sorted data, for O(1) segment costs.
struct Segments {
    s1: Vec<f64>,
    s2: Vec<f64>,
}

impl Segments {
    fn new(sorted: &[f64]) -> Segments {
        // Centring keeps S2 - S1^2/n from cancelling badly when values share a large offset.
        let mean = sorted.iter().sum::<f64>() / sorted.len() as f64;
        let mut s1 = Vec::with_capacity(sorted.len() + 1);
        let mut s2 = Vec::with_capacity(sorted.len() + 1);
        s1.push(0.0);
        s2.push(0.0);
        for &x in sorted {
            let d = x - mean;
            s1.push(s1[s1.len() - 1] + d);
            s2.push(s2[s2.len() - 1] + d * d);
        }
        Segments { s1, s2 }
    }

    /// Sum of squared deviations of sorted[i..j] from its mean.
    fn cost(&self, i: usize, j: usize) -> f64 {
        let n = (j - i) as f64;
        let s = self.s1[j] - self.s1[i];
        (self.s2[j] - self.s2[i] - s * s / n).max(0.0)
    }
}

/// Fills `cur[j]` (and `arg[j]`) for j in `jlo..=jhi`, knowing the best split lies in
/// `ilo..=ihi`.
#[allow(clippy::too_many_arguments)]
fn solve_layer(
    seg: &Segments,
    prev: &[f64],
    cur: &mut [f64],
    arg: &mut [usize],
    m: usize,
    jlo: usize,
    jhi: usize,
    ilo: usize,
    ihi: usize,
) {
    if jlo > jhi {
        return;
    }
    let j = (jlo + jhi) / 2;
    // m clusters over j points: the last cluster is i..j with i >= m - 1 and i <= j - 1.
    let lo = ilo.max(m - 1);
    let hi = ihi.min(j - 1);
    let mut best = f64::INFINITY;
    let mut best_i = lo;
    for (i, &before) in prev.iter().enumerate().take(hi + 1).skip(lo) {
        let c = before + seg.cost(i, j);
        if c < best {
            best = c;
            best_i = i;
        }
    }
    cur[j] = best;
    arg[j] = best_i;
    if j > jlo {
        solve_layer(seg, prev, cur, arg, m, jlo, j - 1, ilo, best_i);
    }
    solve_layer(seg, prev, cur, arg, m, j + 1, jhi, best_i, ihi);
}

/// The optimal `k`-clustering of `values` (any order).
pub fn kmeans_1d(values: &[f64], k: usize) -> Result<KMeans1d, KMeansError> {
    if k == 0 {
        return Err(KMeansError::ZeroClusters);
    }
    if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
        return Err(KMeansError::NonFinite { value });
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let distinct = if sorted.is_empty() {
        0
    } else {
        1 + sorted.windows(2).filter(|w| w[0] != w[1]).count()
    };
    if distinct < k {
        return Err(KMeansError::TooFewDistinct { k, distinct });
    }
    let n = sorted.len();
    let seg = Segments::new(&sorted);
    // layer 1: one cluster over the first j points.
    let mut prev: Vec<f64> = (0..=n)
        .map(|j| if j == 0 { 0.0 } else { seg.cost(0, j) })
        .collect();
    let mut args: Vec<Vec<usize>> = vec![vec![0; n + 1]];
    for m in 2..=k {
        let mut cur = vec![f64::INFINITY; n + 1];
        let mut arg = vec![0usize; n + 1];
        solve_layer(&seg, &prev, &mut cur, &mut arg, m, m, n, m - 1, n - 1);
        prev = cur;
        args.push(arg);
    }
    // Walk the split points back from (k, n).
    let mut bounds = vec![n];
    let mut j = n;
    for m in (2..=k).rev() {
        j = args[m - 1][j];
        bounds.push(j);
    }
    bounds.push(0);
    bounds.reverse();
    let mut centroids = Vec::with_capacity(k);
    let mut sizes = Vec::with_capacity(k);
    let mut sse = 0.0;
    for w in bounds.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mean = sorted[a..b].iter().sum::<f64>() / (b - a) as f64;
        sse += sorted[a..b]
            .iter()
            .map(|x| (x - mean) * (x - mean))
            .sum::<f64>();
        centroids.push(mean);
        sizes.push(b - a);
    }
    Ok(KMeans1d {
        centroids,
        sizes,
        sse,
    })
}

/// Index of the centroid nearest to `x` (ties go to the lower index). `centroids` must be
/// ascending and non-empty.
pub fn nearest(centroids: &[f64], x: f64) -> usize {
    let mut best = 0;
    let mut best_d = f64::INFINITY;
    for (i, &c) in centroids.iter().enumerate() {
        let d = libm::fabs(x - c);
        if d < best_d {
            best = i;
            best_d = d;
        }
    }
    best
}

//! The exact 1-D k-means against brute force: every assignment of tiny data sets to k
//! non-empty clusters is enumerated and the least sum of squares must match.

use proptest::prelude::*;
use robotworld::kmeans::{KMeansError, kmeans_1d, nearest};

/// Least within-cluster SSE over all assignments of `x` to `k` non-empty clusters.
fn brute_force(x: &[f64], k: usize) -> f64 {
    let n = x.len();
    let mut best = f64::INFINITY;
    let total = k.pow(n as u32);
    for code in 0..total {
        let mut c = code;
        let mut label = vec![0; n];
        for l in label.iter_mut() {
            *l = c % k;
            c /= k;
        }
        let mut sse = 0.0;
        let mut ok = true;
        for cl in 0..k {
            let members: Vec<f64> = (0..n).filter(|&i| label[i] == cl).map(|i| x[i]).collect();
            if members.is_empty() {
                ok = false;
                break;
            }
            let m = members.iter().sum::<f64>() / members.len() as f64;
            sse += members.iter().map(|v| (v - m) * (v - m)).sum::<f64>();
        }
        if ok {
            best = best.min(sse);
        }
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn matches_brute_force(x in proptest::collection::vec(0u32..40, 1..8), k in 1usize..4) {
        let x: Vec<f64> = x.into_iter().map(|v| v as f64 / 4.0).collect();
        let mut distinct = x.clone();
        distinct.sort_by(f64::total_cmp);
        distinct.dedup();
        match kmeans_1d(&x, k) {
            Ok(fit) => {
                prop_assert!(distinct.len() >= k);
                let bf = brute_force(&x, k);
                prop_assert!((fit.sse - bf).abs() <= 1e-9 * (1.0 + bf), "dp {} brute {}", fit.sse, bf);
                prop_assert_eq!(fit.sizes.iter().sum::<usize>(), x.len());
                prop_assert!(fit.centroids.windows(2).all(|w| w[0] < w[1]));
                // The optimum is a Lloyd fixed point: every value is nearest its own cluster's
                // centroid, so nearest-centroid assignment reproduces the cluster sizes.
                let mut sizes = vec![0; k];
                for &v in &x { sizes[nearest(&fit.centroids, v)] += 1; }
                prop_assert_eq!(sizes, fit.sizes.clone());
            }
            Err(KMeansError::TooFewDistinct { distinct: d, .. }) => prop_assert!(d < k && d == distinct.len()),
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
    }

    #[test]
    fn order_of_input_does_not_matter(mut x in proptest::collection::vec(0.0f64..10.0, 5..60), k in 1usize..5) {
        let a = kmeans_1d(&x, k);
        x.reverse();
        let b = kmeans_1d(&x, k);
        prop_assert_eq!(a, b);
    }
}

/// An O(k n^2) dynamic programme without the divide-and-conquer shortcut, for larger sets.
fn quadratic_dp(x: &[f64], k: usize) -> f64 {
    let mut s = x.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    let cost = |i: usize, j: usize| {
        let seg = &s[i..j];
        let m = seg.iter().sum::<f64>() / seg.len() as f64;
        seg.iter().map(|v| (v - m) * (v - m)).sum::<f64>()
    };
    let mut d = vec![vec![f64::INFINITY; n + 1]; k + 1];
    d[0][0] = 0.0;
    for m in 1..=k {
        for j in m..=n {
            for i in (m - 1)..j {
                let c = d[m - 1][i] + cost(i, j);
                if c < d[m][j] {
                    d[m][j] = c;
                }
            }
        }
    }
    d[k][n]
}

#[test]
fn matches_quadratic_dp_on_clustered_data() {
    // Three noisy groups plus a spread tail, 120 values.
    let mut x = Vec::new();
    for i in 0..120u32 {
        let base = [0.0, 0.07, 0.2][(i % 3) as usize];
        x.push(base + 0.01 * ((i * 37 % 17) as f64 / 17.0) + if i % 11 == 0 { 0.05 } else { 0.0 });
    }
    for k in 1..=4 {
        let fit = kmeans_1d(&x, k).unwrap();
        let q = quadratic_dp(&x, k);
        assert!((fit.sse - q).abs() < 1e-9, "k={k}: {} vs {}", fit.sse, q);
    }
}

#[test]
fn errors_are_typed() {
    assert_eq!(kmeans_1d(&[1.0], 0), Err(KMeansError::ZeroClusters));
    assert_eq!(
        kmeans_1d(&[1.0, 1.0, 2.0], 3),
        Err(KMeansError::TooFewDistinct { k: 3, distinct: 2 })
    );
    assert!(matches!(
        kmeans_1d(&[1.0, f64::NAN], 1),
        Err(KMeansError::NonFinite { .. })
    ));
    assert!(kmeans_1d(&[], 1).is_err());
}

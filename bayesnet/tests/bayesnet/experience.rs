//! What a robot perceives when it acts: conditional sampling given root evidence against the
//! brute-force conditional distribution, scrambled trials, and one perceived trial added by
//! the online update (the counts are the prior data's plus that trial, counted by hand).

use bayesnet::{Dag, Dataset, Network, Prior, Variable};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A root `A` (2 states), `B | A` (3 states) and `C | A, B` (2 states), fitted to a few rows.
fn chain() -> (Network, Dataset) {
    let vars = vec![
        Variable::new("A", ["a0", "a1"]),
        Variable::new("B", ["b0", "b1", "b2"]),
        Variable::new("C", ["c0", "c1"]),
    ];
    let rows: Vec<Vec<usize>> = vec![
        vec![0, 0, 0],
        vec![0, 1, 1],
        vec![1, 2, 0],
        vec![1, 2, 1],
        vec![1, 0, 1],
        vec![0, 0, 0],
    ];
    let data = Dataset::from_rows(vars, &rows).unwrap();
    let dag = Dag::from_arcs(3, &[(0, 1), (0, 2), (1, 2)]).unwrap();
    (
        Network::fit(&dag, &data, Prior::Bdeu { ess: 1.0 }).unwrap(),
        data,
    )
}

#[test]
fn sampling_given_a_root_draws_from_the_conditional_distribution() {
    let (net, _) = chain();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let n = 40_000;
    let mut freq = [[0.0f64; 2]; 3];
    for _ in 0..n {
        let row = net.sample_given(&[(0, 1)], &mut rng).unwrap();
        assert_eq!(row[0], 1, "the evidence is kept");
        freq[row[1]][row[2]] += 1.0 / n as f64;
    }
    // P(B, C | A = a1) by enumeration of the joint, normalised.
    let mut joint = [[0.0f64; 2]; 3];
    for (b, row) in joint.iter_mut().enumerate() {
        for (c, p) in row.iter_mut().enumerate() {
            *p = net.probability(&[1, b, c]).unwrap();
        }
    }
    let z: f64 = joint.iter().flatten().sum();
    for b in 0..3 {
        for c in 0..2 {
            let p = joint[b][c] / z;
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!(
                (freq[b][c] - p).abs() <= 5.0 * se + 1e-12,
                "{b} {c}: {} vs {p}",
                freq[b][c]
            );
        }
    }
}

#[test]
fn evidence_below_an_unobserved_parent_is_refused() {
    let (net, _) = chain();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let e = net
        .sample_given(&[(2, 0)], &mut rng)
        .unwrap_err()
        .to_string();
    assert!(e.contains("'C'") && e.contains("'A'"), "{e}");
    // With its parents given too it is fine.
    let row = net
        .sample_given(&[(0, 0), (1, 2), (2, 1)], &mut rng)
        .unwrap();
    assert_eq!(row, vec![0, 2, 1]);
    assert!(net.sample_given(&[(0, 5)], &mut rng).is_err());
}

#[test]
fn scrambling_replaces_only_the_named_variables_of_the_chosen_share_of_rows() {
    let (_, data) = chain();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    assert_eq!(
        data.with_scrambled(&["B", "C"], 0.0, &mut rng).unwrap(),
        data
    );
    let big = data
        .select_rows(&(0..3000).map(|r| r % data.n_rows()).collect::<Vec<_>>())
        .unwrap();
    let all = big.with_scrambled(&["B"], 1.0, &mut rng).unwrap();
    assert_eq!(all.column(0), big.column(0));
    assert_eq!(all.column(2), big.column(2));
    // Every B state uniformly often (each about 1000 of 3000).
    let counts = all.state_counts(1);
    assert!(
        counts.iter().all(|&c| (900..1100).contains(&c)),
        "{counts:?}"
    );
    // The same stream gives nested perturbations: a row scrambled at 0.3 is scrambled at 0.6
    // with the same values.
    let low = big
        .with_scrambled(&["B"], 0.3, &mut ChaCha8Rng::seed_from_u64(7))
        .unwrap();
    let high = big
        .with_scrambled(&["B"], 0.6, &mut ChaCha8Rng::seed_from_u64(7))
        .unwrap();
    let changed = |d: &Dataset| {
        (0..d.n_rows())
            .filter(|&r| d.value(r, 1) != big.value(r, 1))
            .count()
    };
    assert!(changed(&low) < changed(&high));
    for r in 0..big.n_rows() {
        if low.value(r, 1) != big.value(r, 1) {
            assert_eq!(low.value(r, 1), high.value(r, 1));
        }
    }
    assert!(data.with_scrambled(&["B"], 1.5, &mut rng).is_err());
    assert!(data.with_scrambled(&["Z"], 0.5, &mut rng).is_err());
}

#[test]
fn one_perceived_trial_adds_one_to_each_family_count_it_matches() {
    let (mut net, data) = chain();
    let before: Vec<Vec<u64>> = (0..3).map(|j| net.counts(j).unwrap().to_vec()).collect();
    let trial = Dataset::from_rows(data.variables().to_vec(), &[vec![1, 0, 0]]).unwrap();
    net.update(&trial).unwrap();
    // A: row 0, state a1 (index 1). B | A: row a1, state b0 (index 1 * 3 + 0).
    // C | A, B: row (a1, b0) = 1 * 3 + 0 = 3, state c0 (index 3 * 2 + 0).
    let mut expected = before.clone();
    expected[0][1] += 1;
    expected[1][3] += 1;
    expected[2][6] += 1;
    for (j, e) in expected.iter().enumerate() {
        assert_eq!(net.counts(j).unwrap(), e.as_slice(), "variable {j}");
    }
    // The hand counts of the union: a1 was seen 3 times before, now 4 of 7.
    assert_eq!(net.counts(0).unwrap(), &[3, 4]);
}

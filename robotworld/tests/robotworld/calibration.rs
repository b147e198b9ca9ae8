//! How close the simulated world comes to the real Baltazar trials (docs/modelling.md §1), and the
//! comparison function itself.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use robotworld::{
    Action, ClusterModel, Colour, DiscreteEffects, DiscreteTrial, DiscretizationSpec, Shape, Size,
    World, compare, read_baltazar, simulate_trials,
};

/// Declared closeness at 254 trials, means over 10 seeds (see robotworld/README.md).
const MAX_WEIGHTED_CELL_TV: f64 = 0.17;
const MAX_MARGINAL_TV: f64 = 0.08;

fn trial(action: Action, effects: [usize; 4]) -> DiscreteTrial {
    DiscreteTrial {
        exp: 1,
        action,
        colour: Colour::Blue,
        shape: Shape::Ball,
        size: Size::Small,
        effects: DiscreteEffects(effects),
    }
}

#[test]
fn comparison_is_zero_for_equal_and_one_for_disjoint_sets() {
    let a = vec![
        trial(Action::Tap, [0, 0, 0, 0]),
        trial(Action::Tap, [1, 0, 0, 0]),
    ];
    let same = compare(&a, &a);
    assert_eq!(same.weighted_cell_tv, 0.0);
    assert_eq!(same.max_marginal_tv(), 0.0);
    let b = vec![
        trial(Action::Tap, [2, 2, 1, 1]),
        trial(Action::Tap, [2, 2, 1, 1]),
    ];
    let disjoint = compare(&a, &b);
    assert_eq!(disjoint.weighted_cell_tv, 1.0);
    // half of a's ObjVel mass is on `slow`, half on `medium`; b is all `fast`.
    let obj_vel = disjoint
        .marginals
        .iter()
        .find(|m| m.variable == "ObjVel")
        .unwrap();
    assert_eq!(obj_vel.tv, 1.0);
    let c = vec![
        trial(Action::Tap, [0, 0, 0, 0]),
        trial(Action::Tap, [2, 2, 1, 1]),
    ];
    assert_eq!(compare(&a, &c).weighted_cell_tv, 0.5);
}

#[test]
#[ignore = "needs the Baltazar trials: BALTAZAR_DATA=DIR holding affdata.tsv; run with --ignored"]
fn simulation_resembles_the_real_trials() {
    let Some(dir) = testsupport::prerequisite::baltazar_dir() else {
        return;
    };
    let path = dir.join("affdata.tsv");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("BALTAZAR_DATA: reading {}: {e}", path.display()));
    let spec = DiscretizationSpec::default();
    let real = read_baltazar(&text, &spec).expect("real table parses");
    assert_eq!(real.len(), 254);
    let world = World::default_world().unwrap();
    let seeds = 10;
    let (mut cell_tv, mut marginal_tv, mut floor) = (0.0, 0.0, 0.0);
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let trials = simulate_trials(&world, 254, &mut rng).unwrap();
        let model = ClusterModel::fit(&trials, &spec).unwrap();
        let c = compare(&model.discretize(&trials), &real);
        if seed == 0 {
            println!("seed 0, 254 trials:\n{}", c.to_markdown());
        }
        cell_tv += c.weighted_cell_tv / seeds as f64;
        marginal_tv += c.max_marginal_tv() / seeds as f64;
        // Noise floor: two independent bootstrap resamples of the real data against each
        // other, i.e. what two 254-trial samples of one distribution score.
        let mut resample = || -> Vec<DiscreteTrial> {
            (0..real.len())
                .map(|_| real[(rng.next_u64() % real.len() as u64) as usize])
                .collect()
        };
        let (r1, r2) = (resample(), resample());
        floor += compare(&r1, &r2).weighted_cell_tv / seeds as f64;
    }
    println!(
        "mean over {seeds} seeds: weighted cell TV {cell_tv:.3} (bootstrap floor {floor:.3}), max marginal TV {marginal_tv:.3}"
    );
    assert!(
        cell_tv <= MAX_WEIGHTED_CELL_TV,
        "weighted cell TV {cell_tv:.3}"
    );
    assert!(
        marginal_tv <= MAX_MARGINAL_TV,
        "max marginal TV {marginal_tv:.3}"
    );
}

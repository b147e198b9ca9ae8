//! Action recognition through the viewpoint model, checked with the crate's counting
//! classifier fitted on the robot's own simulated trials (the lead's pipeline uses the
//! learned Bayesian network instead): the robot recognises its own actions almost always,
//! the default external viewpoint makes every action err about 10 %, and the knobs move
//! the errors smoothly. The viewpoint defaults are tuned so that the pipeline's recogniser,
//! the learned affordance network, errs 10–15 % per action (checked in
//! `stages/tests/stages/affordance_statistics.rs`); this naive-Bayes yardstick, which ignores the
//! dependencies between effects, errs slightly less, so its band here is 7–16 %.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robotworld::{
    Action, ClusterModel, Confusion, CountClassifier, DiscretizationSpec, Evidence, Viewpoint,
    World, simulate_demonstrations, simulate_trials,
};

/// Mean per-action error over `seeds` robots, each trained on its own 254 trials and shown
/// `n` demonstrations per action.
fn external_errors(
    world: &World,
    view: &Viewpoint,
    evidence: Evidence,
    seeds: u64,
    n: usize,
) -> [f64; 3] {
    let spec = DiscretizationSpec::default();
    let mut sum = [0.0; 3];
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let own = simulate_trials(world, 254, &mut rng).unwrap();
        let model = ClusterModel::fit(&own, &spec).unwrap();
        let classifier = CountClassifier::fit(&model.discretize(&own), &spec, 1.0);
        let demos = simulate_demonstrations(world, view, n, &mut rng).unwrap();
        let confusion = Confusion::of(&classifier, &model.discretize(&demos), evidence);
        for a in Action::ALL {
            sum[a.index()] += confusion.error(a);
        }
    }
    sum.map(|s| s / seeds as f64)
}

#[test]
fn robot_recognises_its_own_actions() {
    let world = World::default_world().unwrap();
    let errors = external_errors(&world, &Viewpoint::SELF, Evidence::Effects, 4, 300);
    for a in Action::ALL {
        assert!(
            errors[a.index()] <= 0.05,
            "{}: {:.3}",
            a.name(),
            errors[a.index()]
        );
    }
}

#[test]
fn default_viewpoint_errs_about_ten_percent_for_every_action() {
    let world = World::default_world().unwrap();
    for evidence in [Evidence::Effects, Evidence::EffectsAndObject] {
        let e = external_errors(&world, &world.viewpoint, evidence, 6, 500);
        println!(
            "{evidence:?}: grasp {:.1} %, tap {:.1} %, touch {:.1} %",
            100.0 * e[0],
            100.0 * e[1],
            100.0 * e[2]
        );
        for a in Action::ALL {
            let x = e[a.index()];
            assert!(
                (0.07..=0.16).contains(&x),
                "{evidence:?} {}: {:.3}",
                a.name(),
                x
            );
        }
    }
}

#[test]
fn slower_demonstrator_errs_more_on_grasps_step_by_step() {
    let world = World::default_world().unwrap();
    let mut last = -1.0;
    for speed in [1.3, 1.1, 0.9, 0.7] {
        let mut view = world.viewpoint;
        view.demonstrator.speed = speed;
        let e = external_errors(&world, &view, Evidence::Effects, 2, 300)[Action::Grasp.index()];
        assert!(
            e > last,
            "speed {speed}: grasp error {e:.3} not above {last:.3}"
        );
        last = e;
    }
}

#[test]
fn shorter_demonstrator_touches_err_more() {
    let world = World::default_world().unwrap();
    let mut last = -1.0;
    for hold in [1.2, 0.8, 0.5, 0.3] {
        let mut view = world.viewpoint;
        view.demonstrator.hold = hold;
        let e = external_errors(&world, &view, Evidence::Effects, 2, 300)[Action::Touch.index()];
        assert!(
            e > last,
            "hold {hold}: touch error {e:.3} not above {last:.3}"
        );
        last = e;
    }
}

#[test]
fn scaling_the_noise_scales_exactly_the_random_terms() {
    let world = World::default_world().unwrap();
    let v = world.viewpoint;
    let half = v.with_noise_scaled(0.5);
    assert_eq!(half.noise.velocity_log_sd, 0.5 * v.noise.velocity_log_sd);
    assert_eq!(half.noise.velocity_sd_m_s, 0.5 * v.noise.velocity_sd_m_s);
    assert_eq!(half.noise.contact_log_sd, 0.5 * v.noise.contact_log_sd);
    assert_eq!(half.noise.contact_sd_s, 0.5 * v.noise.contact_sd_s);
    assert_eq!(
        half.perspective.angle_sd_deg,
        0.5 * v.perspective.angle_sd_deg
    );
    // Systematic terms and the demonstrator are untouched; scale 1 is the identity.
    assert_eq!(
        half.perspective.distance_ratio,
        v.perspective.distance_ratio
    );
    assert_eq!(
        half.perspective.view_angle_deg,
        v.perspective.view_angle_deg
    );
    assert_eq!(half.demonstrator, v.demonstrator);
    assert_eq!(v.with_noise_scaled(1.0), v);
    let fast = v.with_speed_scaled(1.5);
    assert_eq!(fast.demonstrator.speed, 1.5 * v.demonstrator.speed);
    assert_eq!((fast.noise, fast.perspective), (v.noise, v.perspective));
    assert_eq!(v.with_speed_scaled(1.0), v);
}

#[test]
fn more_viewpoint_noise_means_more_recognition_errors() {
    let world = World::default_world().unwrap();
    let mut last = -1.0;
    for k in [0.0, 0.5, 1.0, 2.0] {
        let view = world.viewpoint.with_noise_scaled(k);
        let e = external_errors(&world, &view, Evidence::Effects, 2, 300);
        let mean = e.iter().sum::<f64>() / 3.0;
        assert!(
            mean > last,
            "noise x{k}: mean error {mean:.3} not above {last:.3}"
        );
        last = mean;
    }
}

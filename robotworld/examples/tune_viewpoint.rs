//! Hill-climbing search of the viewpoint knobs that brings the external-view recognition
//! error of every action closest to 12.5 % (the middle of the paper's 10–15 %), measured with
//! the crate's counting classifier on robots trained on their own simulated trials. This is
//! how the `viewpoint:` defaults of `datasets/world.yaml` were found.
//!
//! Usage: `cargo run -p robotworld --release --example tune_viewpoint [-- ITERATIONS [SEEDS]]`.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robotworld::dynamics::standard_normal_for_tools as normal;
use robotworld::{
    Action, ClusterModel, Confusion, CountClassifier, DiscretizationSpec, Evidence, Viewpoint,
    World, simulate_demonstrations, simulate_trials,
};

type Knob = (&'static str, fn(&mut Viewpoint) -> &mut f64);

const KNOBS: [Knob; 6] = [
    ("demonstrator.action_speed.grasp", |v| {
        &mut v.demonstrator.action_speed.grasp
    }),
    ("demonstrator.action_speed.tap", |v| {
        &mut v.demonstrator.action_speed.tap
    }),
    ("demonstrator.hold", |v| &mut v.demonstrator.hold),
    ("noise.velocity_log_sd", |v| &mut v.noise.velocity_log_sd),
    ("noise.contact_log_sd", |v| &mut v.noise.contact_log_sd),
    ("noise.contact_sd_s", |v| &mut v.noise.contact_sd_s),
];

struct Robot {
    model: ClusterModel,
    classifier: CountClassifier,
    seed: u64,
}

fn errors(world: &World, view: &Viewpoint, robots: &[Robot]) -> Vec<f64> {
    let mut out = Vec::new();
    for r in robots {
        let mut rng = ChaCha8Rng::seed_from_u64(r.seed + 77);
        let Ok(demos) = simulate_demonstrations(world, view, 400, &mut rng) else {
            return vec![1.0; 6 * robots.len()];
        };
        let d = r.model.discretize(&demos);
        for evidence in [Evidence::Effects, Evidence::EffectsAndObject] {
            let c = Confusion::of(&r.classifier, &d, evidence);
            out.extend(Action::ALL.iter().map(|&a| c.error(a)));
        }
    }
    out
}

fn loss(e: &[f64]) -> f64 {
    e.iter().map(|x| (x - 0.125) * (x - 0.125)).sum::<f64>() / e.len() as f64
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let iterations: usize = args.get(1).map_or(Ok(600), |s| s.parse())?;
    let seeds: u64 = args.get(2).map_or(Ok(4), |s| s.parse())?;
    let world = World::default_world()?;
    let spec = DiscretizationSpec::default();
    let mut robots = Vec::new();
    for seed in 0..seeds {
        let own = simulate_trials(&world, 254, &mut ChaCha8Rng::seed_from_u64(500 + seed))?;
        let model = ClusterModel::fit(&own, &spec)?;
        let classifier = CountClassifier::fit(&model.discretize(&own), &spec, 1.0);
        robots.push(Robot {
            model,
            classifier,
            seed,
        });
    }
    let mut view = world.viewpoint;
    let mut best = loss(&errors(&world, &view, &robots));
    println!("start loss {best:.5}");
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for it in 0..iterations {
        let (name, get) =
            KNOBS[(rand::RngExt::random::<f64>(&mut rng) * KNOBS.len() as f64) as usize];
        let mut trial = view;
        let v = get(&mut trial);
        *v *= libm::exp(0.2 * normal(&mut rng));
        let l = loss(&errors(&world, &trial, &robots));
        if l < best {
            println!("{it:5} {l:.5} {name} -> {:.4}", *get(&mut trial));
            best = l;
            view = trial;
        }
    }
    let e = errors(&world, &view, &robots);
    let mean = |i: usize| e.iter().skip(i).step_by(6).sum::<f64>() / seeds as f64;
    println!(
        "best loss {best:.5}; errors effects-only grasp/tap/touch {:.3} {:.3} {:.3}; with object {:.3} {:.3} {:.3}",
        mean(0),
        mean(1),
        mean(2),
        mean(3),
        mean(4),
        mean(5)
    );
    println!("{view:#?}");
    Ok(())
}

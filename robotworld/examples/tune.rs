//! Hill-climbing search of the world's physical parameters that brings the discretized
//! simulation closest to the real Baltazar trials (weighted cell TV, see `calibration`).
//! This is how the defaults of `datasets/world.yaml` were found; it prints the best values
//! for copying into the file by hand.
//!
//! Usage: `cargo run -p robotworld --release --example tune [-- ITERATIONS [N [SEED]]]`.
//! Needs the real trials: `BALTAZAR_DATA` names the directory holding `affdata.tsv`
//! (docs/modelling.md says where to get it).

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robotworld::dynamics::standard_normal_for_tools as normal;
use robotworld::{
    ClusterModel, DiscreteTrial, DiscretizationSpec, World, compare, read_baltazar, simulate_trials,
};

type Knob = (String, fn(&mut World, usize) -> &mut f64, usize, f64);

/// A knob on one field of the world: its name, where it lives, the kind index it needs and
/// its upper bound (its lower bound is 0).
macro_rules! knob {
    ($($field:ident).+, $max:expr) => {{
        fn field(w: &mut World, _: usize) -> &mut f64 {
            &mut w.$($field).+
        }
        let name = stringify!($($field).+).replace(' ', "");
        (name, field as fn(&mut World, usize) -> &mut f64, 0, $max)
    }};
    (kind $n:expr, $i:expr, $field:ident, $max:expr) => {{
        fn field(w: &mut World, i: usize) -> &mut f64 {
            &mut w.kinds[i].$field
        }
        let name = format!("{} {}", $n, stringify!($field));
        (name, field as fn(&mut World, usize) -> &mut f64, $i, $max)
    }};
}

fn knobs(world: &World) -> Vec<Knob> {
    const INF: f64 = f64::INFINITY;
    let mut k: Vec<Knob> = vec![
        knob!(hand.aperture_m, INF),
        knob!(hand.capture_fraction, 1.0),
        knob!(hand.grip_force_n, INF),
        knob!(hand.finger_speed_m_s, INF),
        knob!(grasp.lift_speed_m_s, INF),
        knob!(grasp.position_sd_m, INF),
        knob!(grasp.slip_min_s, INF),
        knob!(grasp.slip_max_s, INF),
        knob!(hand.mass_kg, INF),
        knob!(hand.radius_m, INF),
        knob!(grasp.bump_speed_fraction, 1.0),
        knob!(tap.hand_speed_m_s, INF),
        knob!(tap.follow_through_s, INF),
        knob!(tap.aim_sd_m, INF),
        knob!(noise.grip_log_sd, INF),
        knob!(noise.breakaway_log_sd, INF),
        knob!(noise.restitution_sd, INF),
    ];
    for (i, kind) in world.kinds.iter().enumerate() {
        let n = format!("kinds[{i}] {} {}", kind.shape.name(), kind.size.name());
        k.extend([
            knob!(kind n, i, width_m, INF),
            knob!(kind n, i, mass_kg, INF),
            knob!(kind n, i, friction, INF),
            knob!(kind n, i, restitution, 1.0),
            knob!(kind n, i, grip_friction, INF),
            knob!(kind n, i, breakaway_m_s, INF),
        ]);
    }
    k
}

/// Plausibility: within a shape, width and mass do not decrease with size.
fn plausible(world: &World) -> bool {
    use robotworld::{Shape, Size};
    world.grasp.slip_min_s <= world.grasp.slip_max_s
        && world.grasp.slip_max_s < world.grasp.hold_s
        && [Shape::Ball, Shape::Box].iter().all(|&shape| {
            let k: Vec<_> = Size::ALL
                .iter()
                .filter_map(|&s| world.kind(shape, s))
                .collect();
            k.windows(2)
                .all(|p| p[0].width_m <= p[1].width_m && p[0].mass_kg <= p[1].mass_kg)
        })
}

fn score(
    world: &World,
    n: usize,
    seed: u64,
    real: &[DiscreteTrial],
    spec: &DiscretizationSpec,
) -> f64 {
    // Two independent simulated data sets, so that the search does not fit one stream.
    (score_one(world, n, seed, real, spec) + score_one(world, n, seed + 1000, real, spec)) / 2.0
}

fn score_one(
    world: &World,
    n: usize,
    seed: u64,
    real: &[DiscreteTrial],
    spec: &DiscretizationSpec,
) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Ok(trials) = simulate_trials(world, n, &mut rng) else {
        return f64::INFINITY;
    };
    let Ok(model) = ClusterModel::fit(&trials, spec) else {
        return f64::INFINITY;
    };
    let c = compare(&model.discretize(&trials), real);
    c.weighted_cell_tv + 0.5 * c.max_marginal_tv()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let iterations: usize = args.get(1).map_or(Ok(1500), |s| s.parse())?;
    let n: usize = args.get(2).map_or(Ok(3000), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(1), |s| s.parse())?;
    let spec = DiscretizationSpec::default();
    let dir = std::env::var_os("BALTAZAR_DATA")
        .ok_or("set BALTAZAR_DATA to the directory holding the real trials' affdata.tsv")?;
    let path = std::path::Path::new(&dir).join("affdata.tsv");
    let real = read_baltazar(&std::fs::read_to_string(&path)?, &spec)?;
    let mut world = World::default_world()?;
    let knobs = knobs(&world);
    if !plausible(&world) {
        return Err(
            "the starting world is implausible (width or mass decreasing with size)".into(),
        );
    }
    let mut best = score(&world, n, seed, &real, &spec);
    println!("start score {best:.4}");
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for it in 0..iterations {
        let (name, get, i, max) =
            &knobs[(rand::RngExt::random::<f64>(&mut rng) * knobs.len() as f64) as usize];
        let mut trial = world.clone();
        let v = get(&mut trial, *i);
        let old = *v;
        *v = (old * libm::exp(0.25 * normal(&mut rng))).min(*max);
        if *v <= 0.0 {
            *v = 1e-3;
        }
        if !plausible(&trial) {
            continue;
        }
        let s = score(&trial, n, seed, &real, &spec);
        if s < best {
            println!(
                "{it:5} {s:.4} {name}: {old:.4} -> {:.4}",
                *get(&mut trial, *i)
            );
            best = s;
            world = trial;
        }
    }
    println!("best score {best:.4}");
    let mut w = world.clone();
    for (name, get, i, _) in &knobs {
        println!("{name} = {:.4}", *get(&mut w, *i));
    }
    println!("noise: {:?}", w.noise);
    println!("kinds:");
    for k in &w.kinds {
        println!(
            "  - {{ shape: {}, size: {}, width_m: {:.3}, mass_kg: {:.3}, friction: {:.3}, restitution: {:.2}, grip_friction: {:.2}, breakaway_m_s: {:.3} }}",
            if k.shape == robotworld::Shape::Ball {
                "ball"
            } else {
                "box"
            },
            k.size.name(),
            k.width_m,
            k.mass_kg,
            k.friction,
            k.restitution,
            k.grip_friction,
            k.breakaway_m_s
        );
    }
    Ok(())
}

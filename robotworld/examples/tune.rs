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

fn knobs(world: &World) -> Vec<Knob> {
    let mut k: Vec<Knob> = vec![
        (
            "hand.aperture_m".into(),
            |w, _| &mut w.hand.aperture_m,
            0,
            f64::INFINITY,
        ),
        (
            "hand.capture_fraction".into(),
            |w, _| &mut w.hand.capture_fraction,
            0,
            1.0,
        ),
        (
            "hand.grip_force_n".into(),
            |w, _| &mut w.hand.grip_force_n,
            0,
            f64::INFINITY,
        ),
        (
            "hand.finger_speed_m_s".into(),
            |w, _| &mut w.hand.finger_speed_m_s,
            0,
            f64::INFINITY,
        ),
        (
            "grasp.lift_speed_m_s".into(),
            |w, _| &mut w.grasp.lift_speed_m_s,
            0,
            f64::INFINITY,
        ),
        (
            "grasp.position_sd_m".into(),
            |w, _| &mut w.grasp.position_sd_m,
            0,
            f64::INFINITY,
        ),
        (
            "grasp.slip_min_s".into(),
            |w, _| &mut w.grasp.slip_min_s,
            0,
            f64::INFINITY,
        ),
        (
            "grasp.slip_max_s".into(),
            |w, _| &mut w.grasp.slip_max_s,
            0,
            f64::INFINITY,
        ),
        (
            "hand.mass_kg".into(),
            |w, _| &mut w.hand.mass_kg,
            0,
            f64::INFINITY,
        ),
        (
            "hand.radius_m".into(),
            |w, _| &mut w.hand.radius_m,
            0,
            f64::INFINITY,
        ),
        (
            "grasp.bump_speed_fraction".into(),
            |w, _| &mut w.grasp.bump_speed_fraction,
            0,
            1.0,
        ),
        (
            "tap.hand_speed_m_s".into(),
            |w, _| &mut w.tap.hand_speed_m_s,
            0,
            f64::INFINITY,
        ),
        (
            "tap.follow_through_s".into(),
            |w, _| &mut w.tap.follow_through_s,
            0,
            f64::INFINITY,
        ),
        (
            "tap.aim_sd_m".into(),
            |w, _| &mut w.tap.aim_sd_m,
            0,
            f64::INFINITY,
        ),
        (
            "noise.grip_log_sd".into(),
            |w, _| &mut w.noise.grip_log_sd,
            0,
            f64::INFINITY,
        ),
        (
            "noise.breakaway_log_sd".into(),
            |w, _| &mut w.noise.breakaway_log_sd,
            0,
            f64::INFINITY,
        ),
        (
            "noise.restitution_sd".into(),
            |w, _| &mut w.noise.restitution_sd,
            0,
            f64::INFINITY,
        ),
    ];
    for i in 0..world.kinds.len() {
        let n = format!(
            "kinds[{i}] {} {}",
            world.kinds[i].shape.name(),
            world.kinds[i].size.name()
        );
        k.push((
            format!("{n} width_m"),
            |w, i| &mut w.kinds[i].width_m,
            i,
            f64::INFINITY,
        ));
        k.push((
            format!("{n} mass_kg"),
            |w, i| &mut w.kinds[i].mass_kg,
            i,
            f64::INFINITY,
        ));
        k.push((
            format!("{n} friction"),
            |w, i| &mut w.kinds[i].friction,
            i,
            f64::INFINITY,
        ));
        k.push((
            format!("{n} restitution"),
            |w, i| &mut w.kinds[i].restitution,
            i,
            1.0,
        ));
        k.push((
            format!("{n} grip_friction"),
            |w, i| &mut w.kinds[i].grip_friction,
            i,
            f64::INFINITY,
        ));
        k.push((
            format!("{n} breakaway_m_s"),
            |w, i| &mut w.kinds[i].breakaway_m_s,
            i,
            f64::INFINITY,
        ));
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

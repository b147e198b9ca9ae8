//! Prints how close the simulated world comes to the real Baltazar trials, per
//! (action, shape, size) cell, and the recognition errors through the viewpoint model.
//!
//! Usage: `cargo run -p robotworld --release --example calibrate [-- WORLD.yaml [SEEDS [N]]]`.

use std::collections::BTreeMap;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robotworld::calibration::effect_code;
use robotworld::{
    ClusterModel, Confusion, CountClassifier, DiscretizationSpec, Evidence, World, compare,
    read_baltazar, simulate_demonstrations, simulate_trials,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let world = match args.get(1) {
        Some(p) if p != "-" => World::from_yaml_file(std::path::Path::new(p))?,
        _ => World::default_world()?,
    };
    let seeds: u64 = args.get(2).map_or(Ok(10), |s| s.parse())?;
    let n: usize = args.get(3).map_or(Ok(254), |s| s.parse())?;
    let spec = DiscretizationSpec::default();
    // The real trials, when BALTAZAR_DATA names their directory (docs/modelling.md).
    let real = std::env::var_os("BALTAZAR_DATA")
        .map(|d| std::path::Path::new(&d).join("affdata.tsv"))
        .and_then(|p| std::fs::read_to_string(p).ok())
        .map(|t| read_baltazar(&t, &spec))
        .transpose()?;
    let mut tvs = Vec::new();
    let mut errs: Vec<[f64; 6]> = Vec::new();
    let mut pooled: BTreeMap<(String, String), BTreeMap<String, usize>> = BTreeMap::new();
    for seed in 0..seeds {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let trials = simulate_trials(&world, n, &mut rng)?;
        let model = ClusterModel::fit(&trials, &spec)?;
        let discrete = model.discretize(&trials);
        if seed == 0 {
            for v in &model.variables {
                println!("{} centroids {:?}", v.name, v.centroids);
            }
        }
        for t in &discrete {
            let cell = format!("{} {} {}", t.action.name(), t.shape.name(), t.size.name());
            *pooled
                .entry((cell, "sim".into()))
                .or_default()
                .entry(effect_code(&t.effects, &spec))
                .or_insert(0) += 1;
        }
        if let Some(real) = &real {
            let c = compare(&discrete, real);
            tvs.push((c.weighted_cell_tv, c.max_marginal_tv(), c.cell_mass_tv));
        }
        let classifier = CountClassifier::fit(&discrete, &spec, 1.0);
        let demos = simulate_demonstrations(&world, &world.viewpoint, 400, &mut rng)?;
        let demo_discrete = model.discretize(&demos);
        let ce = Confusion::of(&classifier, &demo_discrete, Evidence::Effects);
        let co = Confusion::of(&classifier, &demo_discrete, Evidence::EffectsAndObject);
        errs.push([
            ce.error(robotworld::Action::Grasp),
            ce.error(robotworld::Action::Tap),
            ce.error(robotworld::Action::Touch),
            co.error(robotworld::Action::Grasp),
            co.error(robotworld::Action::Tap),
            co.error(robotworld::Action::Touch),
        ]);
        if seed == 0 {
            println!("external view, effects only:\n{}", ce.to_markdown());
            println!("external view, effects + object:\n{}", co.to_markdown());
        }
    }
    if let Some(real) = &real {
        for t in real {
            let cell = format!("{} {} {}", t.action.name(), t.shape.name(), t.size.name());
            *pooled
                .entry((cell, "real".into()))
                .or_default()
                .entry(effect_code(&t.effects, &spec))
                .or_insert(0) += 1;
        }
    }
    let mut last = String::new();
    for ((cell, who), h) in &pooled {
        if *cell != last {
            println!();
            last = cell.clone();
        }
        let total: usize = h.values().sum();
        let mut v: Vec<_> = h.iter().collect();
        v.sort_by(|a, b| b.1.cmp(a.1));
        let s: Vec<String> = v
            .iter()
            .map(|(k, c)| format!("{k} {:.2}", **c as f64 / total as f64))
            .collect();
        println!("{cell:22} {who:4} n={total:5} {}", s.join(", "));
    }
    if !tvs.is_empty() {
        let m = |f: fn(&(f64, f64, f64)) -> f64| tvs.iter().map(f).sum::<f64>() / tvs.len() as f64;
        println!(
            "\nover {} seeds of {n} trials: weighted cell TV mean {:.3} (min {:.3}, max {:.3}); max marginal TV mean {:.3}; cell mass TV mean {:.3}",
            tvs.len(),
            m(|t| t.0),
            tvs.iter().map(|t| t.0).fold(f64::INFINITY, f64::min),
            tvs.iter().map(|t| t.0).fold(0.0, f64::max),
            m(|t| t.1),
            m(|t| t.2)
        );
    }
    let k = errs.len() as f64;
    let mean = |i: usize| 100.0 * errs.iter().map(|e| e[i]).sum::<f64>() / k;
    let lo = |i: usize| 100.0 * errs.iter().map(|e| e[i]).fold(f64::INFINITY, f64::min);
    let hi = |i: usize| 100.0 * errs.iter().map(|e| e[i]).fold(0.0, f64::max);
    for (label, base) in [("effects only", 0), ("effects + object", 3)] {
        println!(
            "external-view error ({label}): grasp {:.1} % [{:.1}-{:.1}], tap {:.1} % [{:.1}-{:.1}], touch {:.1} % [{:.1}-{:.1}]",
            mean(base),
            lo(base),
            hi(base),
            mean(base + 1),
            lo(base + 1),
            hi(base + 1),
            mean(base + 2),
            lo(base + 2),
            hi(base + 2)
        );
    }
    Ok(())
}

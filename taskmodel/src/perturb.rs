//! Deliberately inaccurate models: the extracted tensor with every (object, primitive)
//! outcome distribution mixed with a random one, `d' = (1 − level) · d + level · u` with
//! `u` uniform on the simplex of (removed, same, invalid). One `u` per object and primitive,
//! used on every state and slot where that primitive acts on that object, so the error is
//! the kind an affordance model makes (it mispredicts what an action does to an object) and
//! the left/right symmetry is kept. Outcomes the task rules out (its structural support,
//! e.g. a touched Large Ball is always removed by the human) stay impossible: `u` is
//! restricted to the allowed outcomes and renormalised. `level` 0 returns the model; 1
//! replaces every distribution that has a choice.

use rand::{Rng, RngExt};

use crate::extract::{structural_support, successor};
use crate::outcome::SlotOutcome;
use crate::task::Task;
use crate::tensor::TransitionTensor;

/// The perturbed model (see the module doc). Draws, in object then primitive order, two
/// uniform numbers per pair (objects other than the empty one), whatever `level` is.
pub fn perturb_model<R: Rng + ?Sized>(
    task: &Task,
    model: &TransitionTensor,
    level: f64,
    rng: &mut R,
) -> Result<TransitionTensor, String> {
    if !(0.0..=1.0).contains(&level) {
        return Err(format!(
            "perturbation level {level}: expected a fraction in [0, 1]"
        ));
    }
    let (n_objects, n_primitives) = (task.objects().len(), task.primitives().len());
    let mut mix = vec![[0.0; 3]; n_objects * n_primitives];
    for o in 0..n_objects {
        if o == task.empty_object() {
            continue;
        }
        for p in 0..n_primitives {
            mix[o * n_primitives + p] = uniform_simplex(rng);
        }
    }
    let support = structural_support(task);
    let mut out = model.clone();
    for (a, action) in task.actions().iter().enumerate() {
        for (x, allowed_from_x) in support[a].iter().enumerate() {
            let Some(slots) = task.state_slots(x) else {
                continue;
            };
            let o = slots[action.slot];
            if o == task.empty_object() {
                continue;
            }
            let succ = SlotOutcome::ALL.map(|outcome| successor(task, x, a, outcome));
            let row = &model.p[a][x];
            let mass: Vec<f64> = succ.iter().map(|&y| row[y]).collect();
            let total: f64 = mass.iter().sum();
            if total <= 0.0 {
                return Err(format!(
                    "the model gives action {} in state {} no outcome mass",
                    action.name,
                    task.state_name(x)
                ));
            }
            let allowed = succ.map(|y| allowed_from_x[y]);
            let mut u = mix[o * n_primitives + action.primitive];
            for k in 0..3 {
                if !allowed[k] {
                    u[k] = 0.0;
                }
            }
            let z: f64 = u.iter().sum();
            if z <= 0.0 {
                continue; // nothing the task allows to change
            }
            u.iter_mut().for_each(|v| *v /= z);
            let new = &mut out.p[a][x];
            new.iter_mut().for_each(|v| *v = 0.0);
            for k in 0..3 {
                new[succ[k]] += (1.0 - level) * mass[k] / total + level * u[k];
            }
        }
    }
    Ok(out)
}

/// A point uniform on the 2-simplex: the sorted-uniforms construction (two draws).
fn uniform_simplex<R: Rng + ?Sized>(rng: &mut R) -> [f64; 3] {
    let (a, b): (f64, f64) = (rng.random(), rng.random());
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    [lo, hi - lo, 1.0 - hi]
}

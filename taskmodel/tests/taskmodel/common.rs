//! Shared test fixtures: the recycling task file and a hand-written effect model that returns
//! the numbers of docs/modelling.md §4's table.
#![allow(dead_code, clippy::needless_range_loop)]

use taskmodel::{EffectModel, Task};

pub const TASK_YAML: &str = include_str!("../../../datasets/recycling/task.yaml");
pub const DEMOS_YAML: &str = include_str!("../../../datasets/recycling/demos.yaml");

pub fn recycling() -> Task {
    Task::from_yaml(TASK_YAML, "datasets/recycling/task.yaml")
        .expect("the shipped task file is valid")
}

/// Joint P(ObjVel, Contact | Action, Shape, Size) chosen so that the task's operator mapping
/// yields docs/modelling.md §4's table (removed / same / invalid):
/// Box Grasp .51/.24/.25, Tap 0/.51/.49, Touch 0/.99/.01; small ball Grasp 0/.11/.89,
/// Tap .48/.05/.47, Touch 0/.99/.01; Large Ball Grasp 0/.71/.29, Tap 0/.27/.73.
/// Touch on a Large Ball is not in the data; the model refuses it (the task fixes it).
pub struct TableModel;

const OBJ_VEL: [&str; 3] = ["slow", "medium", "fast"];
const CONTACT: [&str; 2] = ["short", "long"];

impl EffectModel for TableModel {
    fn predict(
        &self,
        evidence: &[(&str, &str)],
        effects: &[&str],
    ) -> Result<Vec<(Vec<String>, f64)>, String> {
        assert_eq!(effects, ["ObjVel", "Contact"]);
        let get = |v: &str| {
            evidence
                .iter()
                .find(|(k, _)| *k == v)
                .map(|(_, s)| *s)
                .ok_or(format!("no {v}"))
        };
        let key = (get("Action")?, get("Shape")?, get("Size")?);
        // (ObjVel, Contact, probability) with positive mass.
        let mass: &[(&str, &str, f64)] = match key {
            ("grasp", "box", "medium") => &[
                ("slow", "long", 0.51),
                ("slow", "short", 0.24),
                ("medium", "short", 0.25),
            ],
            ("tap", "box", "medium") => &[("slow", "short", 0.51), ("medium", "short", 0.49)],
            ("touch", "box", "medium") => &[("slow", "long", 0.99), ("medium", "long", 0.01)],
            ("grasp", "circle", "small") => &[
                ("slow", "short", 0.11),
                ("medium", "long", 0.80),
                ("fast", "short", 0.09),
            ],
            ("tap", "circle", "small") => &[
                ("fast", "short", 0.48),
                ("slow", "short", 0.05),
                ("medium", "short", 0.47),
            ],
            ("touch", "circle", "small") => &[("slow", "long", 0.99), ("fast", "long", 0.01)],
            ("grasp", "circle", "big") => &[("slow", "short", 0.71), ("medium", "short", 0.29)],
            ("tap", "circle", "big") => &[
                ("slow", "short", 0.27),
                ("medium", "short", 0.40),
                ("fast", "short", 0.33),
            ],
            other => return Err(format!("no data for {other:?}")),
        };
        let mut out = Vec::new();
        for v in OBJ_VEL {
            for c in CONTACT {
                let p = mass
                    .iter()
                    .filter(|m| m.0 == v && m.1 == c)
                    .map(|m| m.2)
                    .sum();
                out.push((vec![v.to_string(), c.to_string()], p));
            }
        }
        Ok(out)
    }
}

/// docs/modelling.md §4's table as (removed, same, invalid), indexed [object][primitive] with
/// objects [E, Ball, Box, ball] and primitives [Touch, Tap, Grasp].
pub const OUT: [[[f64; 3]; 3]; 4] = [
    [[0.0; 3]; 3], // E: unused
    [[1.0, 0.0, 0.0], [0.0, 0.27, 0.73], [0.0, 0.71, 0.29]],
    [[0.0, 0.99, 0.01], [0.0, 0.51, 0.49], [0.51, 0.24, 0.25]],
    [[0.0, 0.99, 0.01], [0.48, 0.05, 0.47], [0.0, 0.11, 0.89]],
];

/// The 17-state tensor built by hand from [`OUT`] as docs/modelling.md §4 describes it:
/// x = 4*iL + iR, INV = 16, actions [TcL, TcR, TpL, TpR, GrL, GrR].
pub fn hand_tensor() -> Vec<Vec<Vec<f64>>> {
    let mut p = vec![vec![vec![0.0; 17]; 17]; 6];
    for a in 0..6 {
        let (prim, side) = (a / 2, a % 2);
        for x in 0..17 {
            if x == 16 || x == 0 {
                p[a][x][x] = 1.0;
                continue;
            }
            let (l, r) = (x / 4, x % 4);
            let o = if side == 0 { l } else { r };
            if o == 0 {
                p[a][x][x] = 1.0;
                continue;
            }
            let emptied = if side == 0 { r } else { 4 * l };
            let d = OUT[o][prim];
            p[a][x][emptied] += d[0];
            p[a][x][x] += d[1];
            p[a][x][16] += d[2];
        }
    }
    p
}

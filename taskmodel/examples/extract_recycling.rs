//! Extracts the recycling game's model from docs/modelling.md §4's table (the test fixture's
//! effect model), prints the outcome table, one Fig. 6-style diagram, the projection
//! reports and how long extraction takes with each projection.
//!
//! `cargo run -p taskmodel --release --example extract_recycling`

#[path = "../tests/taskmodel/common.rs"]
mod common;

use std::time::Instant;

use taskmodel::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let task = common::recycling();
    let ex = extract(&task, &common::TableModel, Projection::Qp)?;
    println!("{}", outcome_table_markdown(&task, &ex.outcomes));
    let diagrams = slot_diagrams(&task, &ex.tensor);
    println!("{}", diagrams[1].to_dot());
    println!("qp report: {}", serde_json::to_string(&ex.report)?);

    // A perturbed estimate, so that the QP has work to do.
    let mut raw = ex.raw.clone();
    let allowed = structural_support(&task);
    for (a, m) in raw.p.iter_mut().enumerate() {
        for (x, row) in m.iter_mut().enumerate() {
            for (y, v) in row.iter_mut().enumerate() {
                if allowed[a][x][y] {
                    *v += 0.01 * (((a * 31 + x * 7 + y * 3) % 11) as f64 - 5.0);
                }
            }
        }
    }
    let (_, report) = project(&task, &raw, Projection::Qp)?;
    println!("perturbed qp report: {}", serde_json::to_string(&report)?);

    for method in [Projection::Normalize, Projection::Qp] {
        let reps = 50;
        let start = Instant::now();
        for _ in 0..reps {
            std::hint::black_box(extract(&task, &common::TableModel, method)?);
        }
        let each = start.elapsed().as_secs_f64() / reps as f64;
        println!("extract with {method:?}: {:.3} ms per call", each * 1e3);
    }
    let reps = 50;
    let start = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(project(&task, &raw, Projection::Qp)?);
    }
    println!(
        "qp on the perturbed estimate: {:.3} ms per call",
        start.elapsed().as_secs_f64() / reps as f64 * 1e3
    );
    Ok(())
}

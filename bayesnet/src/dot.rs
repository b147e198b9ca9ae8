//! Graphviz DOT text for graphs and edge posteriors, for drawing (the figures
//! crate or `dot -Tsvg`). Node order and arc order are the index order, so the
//! text is deterministic.

use crate::dag::Dag;

/// Quotes a DOT identifier.
fn quote(name: &str) -> String {
    format!("\"{}\"", name.replace('\\', "\\\\").replace('"', "\\\""))
}

/// A DAG as DOT; with `weights`, arcs are labelled with `weights[i][j]`.
pub(crate) fn dag_to_dot(dag: &Dag, names: &[&str], weights: Option<&[Vec<f64>]>) -> String {
    let name = |i: usize| {
        names
            .get(i)
            .map_or_else(|| i.to_string(), |s| s.to_string())
    };
    let mut out = String::from("digraph bayesnet {\n");
    for i in 0..dag.n() {
        out.push_str(&format!("  {};\n", quote(&name(i))));
    }
    for (i, j) in dag.arcs() {
        match weights {
            Some(w) => out.push_str(&format!(
                "  {} -> {} [label=\"{:.2}\"];\n",
                quote(&name(i)),
                quote(&name(j)),
                w[i][j]
            )),
            None => out.push_str(&format!("  {} -> {};\n", quote(&name(i)), quote(&name(j)))),
        }
    }
    out.push_str("}\n");
    out
}

/// Arcs whose posterior is at least `threshold`, labelled with it and drawn
/// with a pen width growing with it. `posterior[i][j]` is the posterior of `i -> j`.
pub fn edge_posterior_to_dot(names: &[&str], posterior: &[Vec<f64>], threshold: f64) -> String {
    let mut out = String::from("digraph edge_posterior {\n");
    for name in names {
        out.push_str(&format!("  {};\n", quote(name)));
    }
    for (i, row) in posterior.iter().enumerate() {
        for (j, &p) in row.iter().enumerate() {
            if i != j && p >= threshold && p > 0.0 {
                out.push_str(&format!(
                    "  {} -> {} [label=\"{p:.2}\", penwidth={:.2}];\n",
                    quote(names.get(i).copied().unwrap_or("?")),
                    quote(names.get(j).copied().unwrap_or("?")),
                    0.5 + 3.0 * p
                ));
            }
        }
    }
    out.push_str("}\n");
    out
}

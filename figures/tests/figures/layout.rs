//! Layout properties checked against independent truth: ranks equal longest paths computed
//! here by brute force, every edge goes down the layers, no two node boxes overlap, trees
//! are drawn without crossings, and state diagrams keep their ellipses apart.

use std::collections::BTreeSet;

use figures::{GraphDrawing, PlacedNode};
use proptest::prelude::*;

/// A random DAG on `n` nodes: edges only from lower to higher index, so it is acyclic; node
/// order is shuffled by `perm` so that input order does not reveal the ranks.
fn dag_strategy() -> impl Strategy<Value = GraphDrawing> {
    (2usize..11)
        .prop_flat_map(|n| {
            (
                Just(n),
                proptest::collection::vec((0..n, 0..n, proptest::bool::ANY), 0..(2 * n)),
                Just((0..n).collect::<Vec<_>>()).prop_shuffle(),
            )
        })
        .prop_map(|(n, pairs, perm)| {
            let mut g = GraphDrawing::new("random");
            for &i in &perm {
                let group = ["action", "feature", "effect"][i % 3];
                let label = format!("node {i}{}", "x".repeat(i % 4));
                g = g.node(format!("n{i}"), label, group);
            }
            let mut seen = BTreeSet::new();
            for (a, b, labelled) in pairs {
                let (a, b) = (a.min(b), a.max(b));
                if a != b && seen.insert((a, b)) {
                    let label = labelled.then(|| format!("{a}-{b}"));
                    g = g.edge_with(format!("n{a}"), format!("n{b}"), label, Some(0.5));
                }
            }
            let _ = n;
            g
        })
}

/// Longest path from any root, by recursion over predecessors (exponential, fine here).
fn longest_path_rank(g: &GraphDrawing, id: &str) -> usize {
    g.edges
        .iter()
        .filter(|e| e.to == id)
        .map(|e| longest_path_rank(g, &e.from) + 1)
        .max()
        .unwrap_or(0)
}

fn overlap(a: &PlacedNode, b: &PlacedNode) -> bool {
    (a.x - b.x).abs() < (a.width + b.width) / 2.0 && (a.y - b.y).abs() < (a.height + b.height) / 2.0
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn layered_layout_properties(g in dag_strategy()) {
        let lay = g.layered_layout().unwrap();
        prop_assert_eq!(lay.nodes.len(), g.nodes.len());
        let by_id = |id: &str| lay.nodes.iter().find(|p| p.id == id).unwrap();
        for (node, placed) in g.nodes.iter().zip(&lay.nodes) {
            prop_assert_eq!(&node.id, &placed.id);
            let connected = g.edges.iter().any(|e| e.from == node.id || e.to == node.id);
            prop_assert_eq!(placed.isolated, !connected);
            if connected {
                prop_assert_eq!(placed.rank, longest_path_rank(&g, &node.id));
            }
            prop_assert!(placed.x - placed.width / 2.0 >= 0.0 && placed.x + placed.width / 2.0 <= lay.width);
            prop_assert!(placed.y - placed.height / 2.0 >= 0.0 && placed.y + placed.height / 2.0 <= lay.height);
        }
        for (e, routed) in g.edges.iter().zip(&lay.edges) {
            let (a, b) = (by_id(&e.from), by_id(&e.to));
            prop_assert!(a.rank < b.rank, "edge {} -> {} goes from rank {} to {}", e.from, e.to, a.rank, b.rank);
            prop_assert!(a.y < b.y);
            // One route point per layer crossed, strictly descending.
            prop_assert_eq!(routed.points.len(), b.rank - a.rank + 1);
            prop_assert!(routed.points.windows(2).all(|w| w[0].1 < w[1].1));
        }
        for i in 0..lay.nodes.len() {
            for j in i + 1..lay.nodes.len() {
                prop_assert!(!overlap(&lay.nodes[i], &lay.nodes[j]),
                    "{} and {} overlap: {:?} {:?}", lay.nodes[i].id, lay.nodes[j].id, lay.nodes[i], lay.nodes[j]);
            }
        }
        // Same input, same layout.
        prop_assert_eq!(g.layered_layout().unwrap(), lay);
    }

    /// In a forest every vertex (real or dummy) has one parent, so sorting each layer by its
    /// parents' positions removes every crossing; the layout must find such an ordering.
    #[test]
    fn trees_are_drawn_without_crossings(parents in proptest::collection::vec(proptest::option::of(0usize..100), 1..12)) {
        let mut g = GraphDrawing::new("tree").node("n0", "root", "g");
        for (i, p) in parents.iter().enumerate() {
            let i = i + 1;
            g = g.node(format!("n{i}"), format!("n{i}"), "g");
            if let Some(p) = p {
                g = g.edge(format!("n{}", p % i), format!("n{i}"));
            }
        }
        let lay = g.layered_layout().unwrap();
        prop_assert_eq!(lay.crossings, 0);
    }
}

#[test]
fn affordance_network_layout_has_color_apart_and_roots_on_top() {
    let g = crate::common::affordance_network();
    let lay = g.layered_layout().unwrap();
    let get = |id: &str| lay.nodes.iter().find(|p| p.id == id).unwrap();
    assert!(get("C").isolated);
    for root in ["A", "Sh", "S"] {
        assert_eq!(get(root).rank, 0, "{root}");
    }
    // Contact is reached by Action -> ObjVel -> ObjHandVel -> Contact: rank 3.
    assert_eq!(get("Ct").rank, 3);
    let right_of_graph = lay
        .nodes
        .iter()
        .filter(|p| !p.isolated)
        .map(|p| p.x + p.width / 2.0)
        .fold(0.0, f64::max);
    assert!(
        get("C").x - get("C").width / 2.0 > right_of_graph,
        "isolated node must sit apart"
    );
}

#[test]
fn state_layout_keeps_states_apart_and_on_canvas() {
    for n in 1..7 {
        let mut g = GraphDrawing::new("states");
        for i in 0..n {
            g = g.node(format!("s{i}"), format!("State {i}"), "s");
            g = g.edge_with(format!("s{i}"), format!("s{i}"), Some("0.5".into()), None);
            if i > 0 {
                g = g.edge_with(
                    format!("s{}", i - 1),
                    format!("s{i}"),
                    Some("0.5".into()),
                    None,
                );
                g = g.edge_with(
                    format!("s{i}"),
                    format!("s{}", i - 1),
                    Some("0.1".into()),
                    None,
                );
            }
        }
        let lay = g.state_layout().unwrap();
        for (i, a) in lay.states.iter().enumerate() {
            assert!(
                a.x - a.rx >= 0.0 && a.x + a.rx <= lay.width,
                "n={n}: {a:?} off canvas"
            );
            assert!(
                a.y - a.ry >= 0.0 && a.y + a.ry <= lay.height,
                "n={n}: {a:?} off canvas"
            );
            for b in &lay.states[i + 1..] {
                let gap = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
                assert!(gap > a.rx + b.rx, "n={n}: {} and {} too close", a.id, b.id);
            }
        }
        let svg = g.render_transition_svg().unwrap();
        assert!(roxmltree::Document::parse(&svg).is_ok());
    }
}

#[test]
fn dot_export_names_every_node_and_edge() {
    let g = crate::common::affordance_network();
    let dot = g.to_dot();
    for n in &g.nodes {
        assert!(
            dot.contains(&format!("\"{}\" [label=\"{}\"", n.id, n.label)),
            "{}",
            n.id
        );
    }
    for e in &g.edges {
        assert!(dot.contains(&format!("\"{}\" -> \"{}\"", e.from, e.to)));
    }
    assert_eq!(dot.matches("->").count(), g.edges.len());
}

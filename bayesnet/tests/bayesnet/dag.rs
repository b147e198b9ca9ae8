//! DAG operations and CPDAGs, checked against enumeration of all DAGs on four nodes.

use std::collections::BTreeMap;

use bayesnet::{Dag, EdgeMark, Error, Variable};

#[test]
fn counts_of_dags_match_the_known_sequence() {
    // OEIS A003024: 1, 3, 25, 543 labelled DAGs on 1..4 nodes.
    assert_eq!(crate::common::all_dags(1).len(), 1);
    assert_eq!(crate::common::all_dags(2).len(), 3);
    assert_eq!(crate::common::all_dags(3).len(), 25);
    assert_eq!(crate::common::all_dags(4).len(), 543);
}

#[test]
fn building_and_editing() {
    let mut d = Dag::empty(4);
    d.add_arc(0, 1).unwrap();
    d.add_arc(1, 2).unwrap();
    d.add_arc(0, 1).unwrap();
    assert_eq!(d.n_arcs(), 2);
    assert!(matches!(d.add_arc(2, 0), Err(Error::Cycle(_))));
    assert!(d.add_arc(3, 3).is_err());
    assert!(d.add_arc(0, 9).is_err());
    assert!(d.has_path(0, 2) && !d.has_path(2, 0));
    assert_eq!(d.topological_order(), vec![0, 1, 2, 3]);
    assert!(d.remove_arc(0, 1) && !d.remove_arc(0, 1));
    assert!(Dag::from_arcs(3, &[(0, 1), (1, 2), (2, 0)]).is_err());
    assert!(Dag::from_parents(vec![vec![1], vec![]]).is_ok());
    assert!(Dag::from_parents(vec![vec![0]]).is_err());
    assert!(Dag::from_parents(vec![vec![1, 1], vec![]]).is_err());
    let vars = vec![Variable::new("A", ["x"]), Variable::new("B", ["x"])];
    let named = Dag::from_named_arcs(&vars, &[("A", "B")]).unwrap();
    assert_eq!(
        named.to_named_arcs(&vars),
        vec![("A".to_string(), "B".to_string())]
    );
    let msg = Dag::from_named_arcs(&vars, &[("A", "C")])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("'C'") && msg.contains("A, B"), "{msg}");
    let json = serde_json::to_string(&named).unwrap();
    assert_eq!(json, r#"{"parents":[[],[0]]}"#);
    assert!(serde_json::from_str::<Dag>(r#"{"parents":[[1],[0]]}"#).is_err());
    assert!(named.to_dot(&["A", "B"]).contains("\"A\" -> \"B\";"));
}

#[test]
fn topological_order_puts_parents_first() {
    for d in crate::common::all_dags(4) {
        let order = d.topological_order();
        let pos = |v: usize| order.iter().position(|&x| x == v).unwrap();
        for (i, j) in d.arcs() {
            assert!(pos(i) < pos(j));
        }
    }
}

/// Skeleton edges and v-structures.
type Pattern = (Vec<(usize, usize)>, Vec<(usize, usize, usize)>);

/// (skeleton, v-structures) of a DAG: equal exactly for Markov-equivalent DAGs.
fn pattern(d: &Dag) -> Pattern {
    let mut skel: Vec<(usize, usize)> = d
        .arcs()
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect();
    skel.sort();
    let adjacent = |a: usize, b: usize| d.has_arc(a, b) || d.has_arc(b, a);
    let mut v = Vec::new();
    for c in 0..d.n() {
        let ps = d.parents(c);
        for (x, &a) in ps.iter().enumerate() {
            for &b in &ps[x + 1..] {
                if !adjacent(a, b) {
                    v.push((a, c, b));
                }
            }
        }
    }
    (skel, v)
}

#[test]
fn cpdag_marks_exactly_the_arcs_shared_by_the_whole_class() {
    let dags = crate::common::all_dags(4);
    let mut classes: BTreeMap<_, Vec<Dag>> = BTreeMap::new();
    for d in dags {
        classes.entry(pattern(&d)).or_default().push(d);
    }
    // 185 Markov-equivalence classes of DAGs on 4 labelled nodes.
    assert_eq!(classes.len(), 185);
    let mut cpdags = Vec::new();
    for ((skeleton, _), members) in &classes {
        let expected_directed: Vec<(usize, usize)> = {
            let mut v: Vec<(usize, usize)> = members[0]
                .arcs()
                .into_iter()
                .filter(|&(a, b)| members.iter().all(|m| m.has_arc(a, b)))
                .collect();
            v.sort();
            v
        };
        for m in members {
            let c = m.cpdag();
            assert_eq!(
                c.directed_arcs(),
                expected_directed,
                "class of {:?}",
                members[0]
            );
            let mut und: Vec<(usize, usize)> = skeleton
                .iter()
                .copied()
                .filter(|&(a, b)| {
                    !expected_directed.contains(&(a, b)) && !expected_directed.contains(&(b, a))
                })
                .collect();
            und.sort();
            assert_eq!(c.undirected_edges(), und);
            assert_eq!(m.cpdag_shd(&members[0]).unwrap(), 0);
        }
        cpdags.push(members[0].cpdag());
    }
    // Different classes have different CPDAGs, at positive distance.
    for a in 0..cpdags.len() {
        for b in a + 1..cpdags.len() {
            assert!(cpdags[a].shd(&cpdags[b]) > 0);
        }
    }
}

#[test]
fn shd_counts_differing_pairs() {
    // a -> c <- b (a v-structure) versus the chain a -> c -> b.
    let v = Dag::from_arcs(3, &[(0, 2), (1, 2)]).unwrap();
    let chain = Dag::from_arcs(3, &[(0, 2), (2, 1)]).unwrap();
    let c = v.cpdag();
    assert_eq!(c.mark(0, 2), EdgeMark::Forward);
    assert_eq!(c.mark(2, 1), EdgeMark::Backward);
    assert_eq!(chain.cpdag().mark(0, 2), EdgeMark::Undirected);
    assert_eq!(v.cpdag_shd(&chain).unwrap(), 2);
    assert_eq!(v.cpdag_shd(&Dag::empty(3)).unwrap(), 2);
    assert!(v.cpdag_shd(&Dag::empty(4)).is_err());
}

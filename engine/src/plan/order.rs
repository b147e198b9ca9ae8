//! The order stages run in: topological, with declaration order among the stages that are
//! ready (so the order, and every lock, is stable), and a cycle named stage by stage.

/// Kahn's algorithm taking the lowest declaration index among ready stages; on a cycle,
/// returns the stage names along it (first repeated at the end).
pub(crate) fn topo_order(deps: &[Vec<usize>], names: &[&str]) -> Result<Vec<usize>, Vec<String>> {
    let n = deps.len();
    let mut indegree: Vec<usize> = deps.iter().map(Vec::len).collect();
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (s, ds) in deps.iter().enumerate() {
        for &d in ds {
            users[d].push(s);
        }
    }
    let mut ready: std::collections::BTreeSet<usize> =
        (0..n).filter(|&s| indegree[s] == 0).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(s) = ready.pop_first() {
        order.push(s);
        for &u in &users[s] {
            indegree[u] -= 1;
            if indegree[u] == 0 {
                ready.insert(u);
            }
        }
    }
    if order.len() == n {
        return Ok(order);
    }
    // Walk dependencies among the unsorted stages until one repeats.
    let left: Vec<bool> = (0..n).map(|s| indegree[s] > 0).collect();
    let start = (0..n).find(|&s| left[s]).unwrap_or(0);
    let mut path = vec![start];
    let mut cur = start;
    loop {
        let next = deps[cur]
            .iter()
            .copied()
            .find(|&d| left[d])
            .unwrap_or(start);
        if let Some(i) = path.iter().position(|&p| p == next) {
            let mut cycle: Vec<String> = path[i..]
                .iter()
                .rev()
                .map(|&s| names[s].to_string())
                .collect();
            cycle.push(cycle[0].clone());
            return Err(cycle);
        }
        path.push(next);
        cur = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topological_order_is_stable_and_cycles_are_named() {
        // 0 <- 2, 1 <- 2: declaration order among ready stages.
        assert_eq!(
            topo_order(&[vec![], vec![], vec![0, 1]], &["a", "b", "c"]).unwrap(),
            vec![0, 1, 2]
        );
        assert_eq!(
            topo_order(&[vec![1], vec![], vec![]], &["a", "b", "c"]).unwrap(),
            vec![1, 0, 2]
        );
        let cycle = topo_order(&[vec![2], vec![0], vec![1]], &["a", "b", "c"]).unwrap_err();
        assert_eq!(cycle.len(), 4);
        assert_eq!(cycle.first(), cycle.last());
    }
}

//! `pipeline dag`: the stage graph as text, Graphviz dot or JSON.

use crate::plan::{Plan, Source};
use serde_json::json;

fn edges(plan: &Plan) -> Vec<(String, String, String)> {
    // (from, to, label) at stage level, deduplicated, in plan order.
    let mut out = Vec::new();
    for st in &plan.stages {
        for inst in &plan.instances[st.instances.clone()] {
            for (i, src) in inst
                .inputs
                .iter()
                .flat_map(|i| i.sources.iter().map(move |s| (i, s)))
            {
                let e = match src {
                    Source::Stage { stage, output } => (
                        plan.stages[*stage].name.clone(),
                        st.name.clone(),
                        format!("{output} → {}", i.name),
                    ),
                    Source::File { text, .. } => (text.clone(), st.name.clone(), i.name.clone()),
                };
                if !out.contains(&e) {
                    out.push(e);
                }
            }
        }
    }
    out
}

pub fn text(plan: &Plan) -> String {
    let mut s = String::new();
    for st in &plan.stages {
        let n = st.instances.len();
        let size = if st.is_matrix() {
            format!(" ×{n}")
        } else {
            String::new()
        };
        s.push_str(&format!("{} ({}){size}\n", st.name, st.kind.name()));
        for (name, from) in &st.inputs_written {
            // Resolved for a plain stage (references substituted); as written for a matrix.
            let resolved = match &plan.instances[st.instances.clone()] {
                [one] => one
                    .inputs
                    .iter()
                    .find(|i| &i.name == name)
                    .map(|i| plan.sources_text(&i.sources)),
                _ => None,
            };
            match resolved {
                Some(r) if r != *from => s.push_str(&format!("    {name} <- {r} ({from})\n")),
                _ => s.push_str(&format!("    {name} <- {from}\n")),
            }
        }
    }
    s
}

pub fn dot(plan: &Plan) -> String {
    let q = |s: &str| serde_json::to_string(s).unwrap_or_default();
    let mut s = String::from("digraph pipeline {\n  rankdir=LR;\n  node [shape=box];\n");
    for st in &plan.stages {
        let size = if st.is_matrix() {
            format!(" ×{}", st.instances.len())
        } else {
            String::new()
        };
        s.push_str(&format!(
            "  {} [label={}];\n",
            q(&st.name),
            q(&format!("{}\n{}{size}", st.name, st.kind.name()))
        ));
    }
    let mut files = Vec::new();
    for (from, to, label) in edges(plan) {
        if plan.stage_index(&from).is_none() && !files.contains(&from) {
            s.push_str(&format!("  {} [shape=note];\n", q(&from)));
            files.push(from.clone());
        }
        s.push_str(&format!(
            "  {} -> {} [label={}];\n",
            q(&from),
            q(&to),
            q(&label)
        ));
    }
    s.push_str("}\n");
    s
}

pub fn json(plan: &Plan) -> serde_json::Value {
    let stages: Vec<_> = plan
        .stages
        .iter()
        .map(|st| {
            json!({
                "name": st.name,
                "kind": st.kind.name(),
                "version": st.kind.version(),
                "instances": st.instances.len(),
                "matrix": st.matrix.as_ref().map(|m| m.iter().map(|(k, v)| json!({"key": k, "values": v})).collect::<Vec<_>>()),
                "inputs": st.inputs_written.iter().map(|(n, f)| json!({"name": n, "from": f})).collect::<Vec<_>>(),
                "deps": st.deps.iter().map(|&d| plan.stages[d].name.clone()).collect::<Vec<_>>(),
            })
        })
        .collect();
    let edges: Vec<_> = edges(plan)
        .into_iter()
        .map(|(f, t, l)| json!({"from": f, "to": t, "label": l}))
        .collect();
    json!({"file": plan.file, "stages": stages, "edges": edges})
}

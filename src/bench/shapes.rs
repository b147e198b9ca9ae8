//! The shapes `pipeline bench-engine` measures, written for each tool: a pipeline file, a
//! Makefile, a Snakefile and a dvc.yaml of the same stages, the same late readers of one
//! param.

/// A shape to measure: named stages, each after some others; `late` stages also read the
/// late param.
pub struct Shape {
    pub title: String,
    /// (name, after, reads the late param), in dependency order.
    pub stages: Vec<(String, Vec<String>, bool)>,
}

/// prep → clean → feat → {model_a, model_b} → eval; `late_k` is read by model_b and eval.
pub fn six_stages() -> Shape {
    let s = |n: &str, after: &[&str], late: bool| {
        (
            n.to_string(),
            after.iter().map(|a| a.to_string()).collect(),
            late,
        )
    };
    Shape {
        title: "6 stages".into(),
        stages: vec![
            s("prep", &[], false),
            s("clean", &["prep"], false),
            s("feat", &["clean"], false),
            s("model_a", &["feat"], false),
            s("model_b", &["feat"], true),
            s("eval", &["model_a"], true),
        ],
    }
}

/// prep → N-way fan-out → agg; `late_k` is read by agg only.
pub fn fan_out(n: usize) -> Shape {
    let mut stages = vec![("prep".to_string(), Vec::new(), false)];
    let names: Vec<String> = (0..n).map(|i| format!("sweep_{i}")).collect();
    for name in &names {
        stages.push((name.clone(), vec!["prep".to_string()], false));
    }
    stages.push(("agg".to_string(), names, true));
    Shape {
        title: format!("{} stages (prep → {n}-way matrix → agg)", n + 2),
        stages,
    }
}

/// The pipeline file of a shape: a fan-out is one matrix stage, as a user would write it.
pub fn pipeline_yaml(shape: &Shape) -> String {
    let fan = shape.stages.len() - 2;
    let mut p = String::from("version: 1\nseed: 1\nparams:\n  late_k: 1\nstages:\n");
    if shape.stages.iter().any(|s| s.0 == "agg") {
        p += &format!(
            "  prep:\n    uses: sleep\n    params: {{ms: 0, tag: prep}}\n  sweep:\n    uses: sleep\n    matrix: {{trial: {{range: [0, {fan}]}}}}\n    params: {{ms: 0, tag: \"${{matrix.trial}}\"}}\n    inputs: {{after: prep.done}}\n  agg:\n    uses: sleep\n    params: {{ms: 0, tag: \"${{params.late_k}}\"}}\n    inputs: {{after: sweep.done}}\n"
        );
        return p;
    }
    for (name, after, late) in &shape.stages {
        let tag = if *late {
            "\"${params.late_k}\"".to_string()
        } else {
            name.clone()
        };
        p += &format!("  {name}:\n    uses: sleep\n    params: {{ms: 0, tag: {tag}}}\n");
        if let Some(a) = after.first() {
            p += &format!("    inputs: {{after: {a}.done}}\n");
        }
    }
    p
}

/// A Makefile of a shape: each stage touches NAME.done; late stages depend on late_k.txt.
pub fn makefile(shape: &Shape) -> String {
    let ends: Vec<String> = ends(shape).iter().map(|n| format!("{n}.done")).collect();
    let mut m = format!("all: {}\n", ends.join(" "));
    for (name, after, late) in &shape.stages {
        let mut deps: Vec<String> = after.iter().map(|a| format!("{a}.done")).collect();
        if *late {
            deps.push("late_k.txt".into());
        }
        m += &format!("{name}.done: {}\n\t@touch $@\n", deps.join(" "));
    }
    m
}

/// A Snakefile of a shape: late stages take the config value as a param (a change reruns
/// them: Snakemake's default rerun triggers include params).
pub fn snakefile(shape: &Shape) -> String {
    let ends: Vec<String> = ends(shape)
        .iter()
        .map(|n| format!("\"{n}.done\""))
        .collect();
    let mut s = format!(
        "configfile: \"config.yaml\"\n\nrule all:\n    input: {}\n\n",
        ends.join(", ")
    );
    for (name, after, late) in &shape.stages {
        s += &format!("rule {name}:\n");
        if !after.is_empty() {
            let ins: Vec<String> = after.iter().map(|a| format!("\"{a}.done\"")).collect();
            s += &format!("    input: {}\n", ins.join(", "));
        }
        s += &format!("    output: \"{name}.done\"\n");
        if *late {
            s += "    params: k=config[\"late_k\"]\n";
        }
        s += "    shell: \"touch {output}\"\n\n";
    }
    s
}

/// A dvc.yaml of a shape: late stages declare the param `late_k` of params.yaml. Each stage
/// writes its own name, so that outputs differ.
pub fn dvc_yaml(shape: &Shape) -> String {
    let mut d = String::from("stages:\n");
    for (name, after, late) in &shape.stages {
        d += &format!("  {name}:\n    cmd: echo {name} > {name}.done\n");
        if !after.is_empty() {
            d += "    deps:\n";
            for a in after {
                d += &format!("      - {a}.done\n");
            }
        }
        if *late {
            d += "    params:\n      - late_k\n";
        }
        d += &format!("    outs:\n      - {name}.done\n");
    }
    d
}

/// Stages nothing depends on.
pub fn ends(shape: &Shape) -> Vec<&str> {
    shape
        .stages
        .iter()
        .filter(|(n, _, _)| !shape.stages.iter().any(|(_, after, _)| after.contains(n)))
        .map(|(n, _, _)| n.as_str())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shape_has_the_same_stages_and_late_readers_in_each_tool() {
        for shape in [six_stages(), fan_out(5)] {
            let mk = makefile(&shape);
            let sm = snakefile(&shape);
            let dv = dvc_yaml(&shape);
            for (name, _, late) in &shape.stages {
                assert!(
                    mk.contains(&format!("\n{name}.done:")),
                    "{name} in Makefile"
                );
                assert!(sm.contains(&format!("rule {name}:")), "{name} in Snakefile");
                assert!(dv.contains(&format!("  {name}:\n")), "{name} in dvc.yaml");
                let mk_line = mk
                    .lines()
                    .find(|l| l.starts_with(&format!("{name}.done:")))
                    .unwrap();
                assert_eq!(mk_line.contains("late_k.txt"), *late, "{mk_line}");
            }
            let lates = shape.stages.iter().filter(|s| s.2).count();
            assert_eq!(sm.matches("config[\"late_k\"]").count(), lates);
            assert_eq!(dv.matches("- late_k").count(), lates);
        }
        assert_eq!(ends(&six_stages()), vec!["model_b", "eval"]);
        assert_eq!(ends(&fan_out(3)), vec!["agg"]);
    }
}

//! The shapes `pipeline bench-engine` measures, written for each tool: a pipeline file of
//! `command` stages, a Makefile, a Snakefile and a dvc.yaml of the same stages, each stage
//! running the same shell command in every tool (`echo NAME > NAME.done`, the late readers
//! `echo NAME K > NAME.done` with K the late param), so that the tools are compared like
//! with like: one `sh -c` per executed stage, one small output file.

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

/// Whether a shape is a fan-out (written as one matrix stage in the pipeline file).
pub fn is_fan_out(shape: &Shape) -> bool {
    shape.stages.iter().any(|s| s.0 == "agg")
}

/// The stages a forced run names (`--force STAGE` each): every stage of the pipeline file.
pub fn pipeline_stage_names(shape: &Shape) -> Vec<String> {
    if is_fan_out(shape) {
        ["prep", "sweep", "agg"].map(String::from).to_vec()
    } else {
        shape.stages.iter().map(|s| s.0.clone()).collect()
    }
}

/// One `command` stage running `echo WORDS > {outputs.done}` through `sh -c`, after `after`.
fn command_stage(name: &str, words: &str, params: &str, after: Option<&str>) -> String {
    let mut s = format!(
        "  {name}:\n    uses: command\n    shell: true\n    run: echo {words} > {{outputs.done}}\n    outputs: {{done: {name}.done}}\n"
    );
    if !params.is_empty() {
        s += &format!("    params:\n      {params}\n");
    }
    if let Some(a) = after {
        s += &format!("    inputs: {{after: {a}.done}}\n");
    }
    s
}

/// The pipeline file of a shape: a fan-out is one matrix stage, as a user would write it.
pub fn pipeline_yaml(shape: &Shape) -> String {
    let mut p = String::from("version: 1\nseed: 1\nparams:\n  late_k: 1\nstages:\n");
    let late = "late_k: ${params.late_k}";
    if is_fan_out(shape) {
        let fan = shape.stages.len() - 2;
        p += &command_stage("prep", "prep", "", None);
        p += &command_stage(
            "sweep",
            "sweep_{params.trial}",
            "trial: ${matrix.trial}",
            Some("prep"),
        );
        p += &format!("    matrix: {{trial: {{range: [0, {fan}]}}}}\n");
        p += &command_stage("agg", "agg {params.late_k}", late, Some("sweep"));
        return p;
    }
    for (name, after, is_late) in &shape.stages {
        let (words, params) = if *is_late {
            (format!("{name} {{params.late_k}}"), late)
        } else {
            (name.clone(), "")
        };
        p += &command_stage(name, &words, params, after.first().map(String::as_str));
    }
    p
}

/// A Makefile of a shape: each stage writes NAME.done; late stages depend on late_k.txt and
/// read it (`$(file <late_k.txt)`, no extra process).
pub fn makefile(shape: &Shape) -> String {
    let ends: Vec<String> = ends(shape).iter().map(|n| format!("{n}.done")).collect();
    let mut m = format!("LATE_K := $(file <late_k.txt)\nall: {}\n", ends.join(" "));
    for (name, after, late) in &shape.stages {
        let mut deps: Vec<String> = after.iter().map(|a| format!("{a}.done")).collect();
        let words = if *late {
            deps.push("late_k.txt".into());
            format!("{name} $(LATE_K)")
        } else {
            name.clone()
        };
        m += &format!("{name}.done: {}\n\t@echo {words} > $@\n", deps.join(" "));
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
            s += &format!("    shell: \"echo {name} {{params.k}} > {{output}}\"\n\n");
        } else {
            s += &format!("    shell: \"echo {name} > {{output}}\"\n\n");
        }
    }
    s
}

/// A dvc.yaml of a shape: late stages declare the param `late_k` of params.yaml and read it
/// through DVC's templating (`${late_k}`).
pub fn dvc_yaml(shape: &Shape) -> String {
    let mut d = String::from("stages:\n");
    for (name, after, late) in &shape.stages {
        let words = if *late {
            format!("{name} ${{late_k}}")
        } else {
            name.clone()
        };
        d += &format!("  {name}:\n    cmd: echo {words} > {name}.done\n");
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

    /// The shell command each tool's file gives `stage`, with the tool's own spelling of
    /// the output and the late param replaced by one spelling.
    fn commands(text: &str, prefix: &str) -> Vec<String> {
        text.lines()
            .filter_map(|l| l.trim_start().strip_prefix(prefix))
            .map(|c| {
                c.trim_matches('"')
                    .replace("{outputs.done}", "OUT")
                    .replace("{output}", "OUT")
                    .replace("$@", "OUT")
                    .replace("{params.late_k}", "K")
                    .replace("{params.k}", "K")
                    .replace("$(LATE_K)", "K")
                    .replace("${late_k}", "K")
            })
            .collect()
    }

    #[test]
    fn every_tool_runs_the_same_shell_command_for_each_stage_of_the_six() {
        let shape = six_stages();
        let mut expected: Vec<String> = shape
            .stages
            .iter()
            .map(|(n, _, late)| format!("echo {n}{} > OUT", if *late { " K" } else { "" }))
            .collect();
        let ours = commands(&pipeline_yaml(&shape), "run: ");
        assert_eq!(ours, expected);
        assert_eq!(commands(&makefile(&shape), "@"), expected);
        assert_eq!(commands(&snakefile(&shape), "shell: "), expected);
        // DVC names its output itself.
        for e in &mut expected {
            let name = e.split(' ').nth(1).unwrap().to_string();
            *e = e.replace("OUT", &format!("{name}.done"));
        }
        assert_eq!(commands(&dvc_yaml(&shape), "cmd: "), expected);
    }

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
        let fan = pipeline_yaml(&fan_out(3));
        assert!(fan.contains("matrix: {trial: {range: [0, 3]}}"), "{fan}");
        assert_eq!(fan.matches("uses: command").count(), 3);
    }
}

//! `pipeline init --template python`: a small lab project that is not the paper, embedded
//! in the binary from `templates/python/`. A Python stage (standard library only) trains a
//! logistic regression on the CSV files of `data/` inside the project's virtual environment
//! (`.venv`, made with `python3 -m venv .venv`), writes a model directory and its metrics; a
//! second stage evaluates the model on a glob of held-out files; a sweep over the learning
//! rate is declared; a `.gitignore` keeps the store and the environment out of git. The
//! book's page `docs/guide/lab.md` walks through it.

/// The template's files, as (path relative to the project, text).
pub const FILES: &[(&str, &str)] = &[
    (
        "pipeline.yaml",
        include_str!("../../templates/python/pipeline.yaml"),
    ),
    ("train.py", include_str!("../../templates/python/train.py")),
    (
        "evaluate.py",
        include_str!("../../templates/python/evaluate.py"),
    ),
    (
        "data/part-1.csv",
        include_str!("../../templates/python/data/part-1.csv"),
    ),
    (
        "data/part-2.csv",
        include_str!("../../templates/python/data/part-2.csv"),
    ),
    (
        "data/holdout-1.csv",
        include_str!("../../templates/python/data/holdout-1.csv"),
    ),
    (
        ".gitignore",
        include_str!("../../templates/python/.gitignore"),
    ),
];

/// What to do after writing the template (`cd` prefix given).
pub fn next_steps(cd: &str) -> String {
    format!(
        "next: {cd}python3 -m venv .venv && pipeline run && pipeline exp run lr_sweep && pipeline exp show lr_sweep"
    )
}

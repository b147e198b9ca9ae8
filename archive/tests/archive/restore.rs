//! The restore layout: relative inputs keep their path text relative to the restored
//! workspace (also above it, through `up/` levels), absolute inputs go below `absolute/`,
//! nothing can name a place outside the restore directory, and two inputs with different
//! bytes never share a file.

use std::path::{Component, Path};

use archive::{ArchiveError, InputFile, restore_layout};
use proptest::prelude::*;

fn input(path: &str, bytes: &[u8]) -> InputFile {
    InputFile::new(path, bytes.to_vec())
}

const PIPELINE_HASH: &str = "0000000000000000000000000000000000000000000000000000000000000000";

fn layout(paths: &[&str]) -> Result<archive::RestoreLayout, ArchiveError> {
    let inputs: Vec<InputFile> = paths.iter().map(|p| input(p, p.as_bytes())).collect();
    restore_layout("pipeline.yaml", PIPELINE_HASH, &inputs)
}

fn files(l: &archive::RestoreLayout) -> Vec<String> {
    l.files
        .iter()
        .map(|(_, p)| p.to_string_lossy().into_owned())
        .collect()
}

#[test]
fn inputs_inside_the_workspace_keep_their_place() {
    let l = layout(&["datasets/world.yaml", "./datasets/recycling/task.yaml"]).unwrap();
    assert_eq!(l.workspace, Path::new("workspace"));
    assert_eq!(l.pipeline_file, Path::new("workspace/pipeline.yaml"));
    assert_eq!(
        files(&l),
        [
            "workspace/datasets/world.yaml",
            "workspace/datasets/recycling/task.yaml"
        ]
    );
}

#[test]
fn inputs_above_the_workspace_nest_it_deeper() {
    let l = layout(&[
        "../outside/data/x.tsv",
        "../../top.json",
        "data/../../y",
        "d/z",
    ])
    .unwrap();
    assert_eq!(l.workspace, Path::new("up/up/workspace"));
    assert_eq!(
        files(&l),
        [
            "up/up/outside/data/x.tsv",
            "up/top.json",
            "up/up/y",
            "up/up/workspace/d/z"
        ]
    );
}

#[test]
fn absolute_inputs_go_below_absolute() {
    let l = layout(&["/data/robot/trials.tsv", "/../etc/x", "../rel"]).unwrap();
    assert_eq!(l.workspace, Path::new("up/workspace"));
    assert_eq!(
        files(&l),
        ["absolute/data/robot/trials.tsv", "absolute/etc/x", "up/rel"]
    );
}

#[test]
fn the_same_file_under_two_names_is_fine_with_the_same_bytes_only() {
    let same = [input("data/x", b"1"), input("./data/x", b"1")];
    let l = restore_layout("pipeline.yaml", PIPELINE_HASH, &same).unwrap();
    assert_eq!(l.files[0].1, l.files[1].1);

    let differ = [input("data/x", b"1"), input("./data/x", b"2")];
    let e = restore_layout("pipeline.yaml", PIPELINE_HASH, &differ)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'./data/x'") && e.contains("as input 'data/x', with different bytes"),
        "{e}"
    );

    // A pipeline that reads its own file: fine when the bytes are the pipeline file's.
    let me = input("./pipeline.yaml", b"version: 1\n");
    let l = restore_layout(
        "pipeline.yaml",
        &me.blake3.clone(),
        std::slice::from_ref(&me),
    )
    .unwrap();
    assert_eq!(l.files[0].1, l.pipeline_file);
    let e = restore_layout("pipeline.yaml", PIPELINE_HASH, &[me])
        .unwrap_err()
        .to_string();
    assert!(e.contains("as the pipeline file pipeline.yaml"), "{e}");
}

#[test]
fn paths_that_name_no_file_are_refused() {
    for (bad, why) in [
        ("", "empty"),
        (".", "directory"),
        ("data/..", "directory"),
        ("/", "directory"),
        ("a\0b", "NUL"),
    ] {
        let e = layout(&[bad]).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("cannot restore input file '{bad}'")) && e.contains(why),
            "{bad:?}: {e}"
        );
    }
    let e = restore_layout("../pipeline.yaml", PIPELINE_HASH, &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("plain file name"), "{e}");
}

/// Lexical resolution, as an independent oracle: `..` pops (never above the start for an
/// absolute path), `.` is skipped.
fn resolve(base: &[String], text: &str) -> Option<Vec<String>> {
    let mut out: Vec<String> = if text.starts_with('/') {
        vec![]
    } else {
        base.to_vec()
    };
    for part in text.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                if out.pop().is_none() && !text.starts_with('/') {
                    return None; // would leave the restore directory
                }
            }
            name => out.push(name.to_string()),
        }
    }
    Some(out)
}

fn path_text() -> impl Strategy<Value = String> {
    (
        any::<bool>(),
        prop::collection::vec(
            prop::sample::select(vec!["..", ".", "a", "b", "up", "workspace", "absolute"]),
            1..7,
        ),
    )
        .prop_map(|(abs, parts)| format!("{}{}", if abs { "/" } else { "" }, parts.join("/")))
}

proptest! {
    #[test]
    fn restored_paths_stay_inside_and_resolve_like_the_original(
        texts in prop::collection::vec(path_text(), 1..6),
    ) {
        let inputs: Vec<InputFile> = texts.iter().map(|t| input(t, t.as_bytes())).collect();
        let Ok(l) = restore_layout("pipeline.yaml", PIPELINE_HASH, &inputs) else {
            return Ok(());
        };
        let ws: Vec<String> = l
            .workspace
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        for (text, restored) in &l.files {
            // Only plain names: joined to the restore directory it stays inside.
            prop_assert!(restored.components().all(|c| matches!(c, Component::Normal(_))));
            let parts: Vec<String> = restored
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            if text.starts_with('/') {
                let mut want = vec![archive::ABSOLUTE_DIR.to_string()];
                want.extend(resolve(&[], text).unwrap());
                prop_assert_eq!(parts, want);
            } else {
                // The restored pipeline reads the same text from the restored workspace.
                let want = resolve(&ws, text);
                prop_assert_eq!(Some(parts.clone()), want);
                prop_assert!(parts[0] != archive::ABSOLUTE_DIR);
            }
        }
        // Different bytes never share a file.
        for (i, a) in l.files.iter().enumerate() {
            for (j, b) in l.files.iter().enumerate() {
                if a.1 == b.1 {
                    prop_assert_eq!(&inputs[i].blake3, &inputs[j].blake3);
                }
            }
            prop_assert_ne!(&a.1, &l.pipeline_file);
        }
    }
}

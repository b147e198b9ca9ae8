//! Digests the source of the engine's own stage kinds for their code identity (see
//! `StageKind::code`) into `$OUT_DIR/engine_code.rs`: `BUILTIN` is `src/kinds/builtin.rs`,
//! `COMMAND` every file of `src/kinds/command/` (how programs are planned and run), one
//! component per file.

use std::path::{Path, PathBuf};

fn digest(path: &Path, name: &str) -> String {
    let bytes = std::fs::read(path).unwrap_or_default();
    let mut h = blake3::Hasher::new();
    h.update(name.as_bytes());
    h.update(&[0]);
    h.update(&(bytes.len() as u64).to_le_bytes());
    h.update(&bytes);
    h.finalize().to_hex().to_string()
}

/// The `.rs` files of `dir` (relative to the manifest), sorted.
fn files_of(manifest: &Path, dir: &str) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(manifest.join(dir))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| n.ends_with(".rs"))
        .map(|n| format!("{dir}/{n}"))
        .collect();
    out.sort();
    out
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    println!("cargo:rerun-if-changed=src/kinds/command");
    let kinds = [
        ("BUILTIN", vec!["src/kinds/builtin.rs".to_string()]),
        ("COMMAND", files_of(&manifest, "src/kinds/command")),
    ];
    let mut out = String::new();
    for (konst, files) in kinds {
        let mut entries = Vec::new();
        for file in files {
            println!("cargo:rerun-if-changed={file}");
            let name = format!("engine/{file}");
            entries.push(format!(
                "({name:?}, {:?})",
                digest(&manifest.join(&file), &name)
            ));
        }
        out.push_str(&format!(
            "pub const {konst}: &[(&str, &str)] = &[{}];\n",
            entries.join(", ")
        ));
    }
    let dest =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("engine_code.rs");
    std::fs::write(dest, out).expect("writing engine_code.rs");
}

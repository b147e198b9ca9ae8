//! Digests the source of the engine's own stage kinds (`src/builtin.rs`, `src/command.rs`)
//! for their code identity (see `StageKind::code`), into `$OUT_DIR/engine_code.rs`.

use std::path::PathBuf;

fn digest(path: &std::path::Path, name: &str) -> String {
    let bytes = std::fs::read(path).unwrap_or_default();
    let mut h = blake3::Hasher::new();
    h.update(name.as_bytes());
    h.update(&[0]);
    h.update(&(bytes.len() as u64).to_le_bytes());
    h.update(&bytes);
    h.finalize().to_hex().to_string()
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let mut out = String::new();
    for (konst, file) in [("BUILTIN", "src/builtin.rs"), ("COMMAND", "src/command.rs")] {
        println!("cargo:rerun-if-changed={file}");
        let name = format!("engine/{file}");
        out.push_str(&format!(
            "pub const {konst}: &[(&str, &str)] = &[({name:?}, {:?})];\n",
            digest(&manifest.join(file), &name)
        ));
    }
    let dest =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("engine_code.rs");
    std::fs::write(dest, out).expect("writing engine_code.rs");
}

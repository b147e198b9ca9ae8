//! How the `pipeline` binary is linked (a module of the build script, `build.rs`).
//!
//! A command that finds nothing to do (a replayed no-op, a `status`, `--version`) spends
//! most of its CPU starting the process: the kernel maps the binary and faults its pages
//! in, the dynamic loader maps and relocates the C and maths libraries. On Linux with GNU
//! tools the link makes three choices against that, each with a fallback to the plain
//! link when what it needs is missing (docs/speed.md, "How the binary is linked", has the
//! measurements):
//! - **position-dependent** (`-no-pie`): a PIE of this size starts by applying some 34,000
//!   relative relocations (about 140 written pages); at a fixed address those tables are
//!   final in the file.
//! - **static against glibc's archives** (`libc.a`, `libm.a`, GCC's `libgcc_eh.a`), when
//!   the C compiler finds them: no loader, no library to map or relocate. rustc names the
//!   libraries itself (`-lc -lm -lgcc_s …`, dynamic), so the static archives are put in
//!   their place by linker scripts of the same names in a folder searched first (a plain
//!   `-static` would be undone by rustc's `-Bdynamic`). Only the binaries link this way;
//!   test executables keep the default. `PIPELINE_LINK=dynamic` turns it off.
//! - **startup code first** (lld's `--symbol-ordering-file`, `link/startup-symbols.txt`):
//!   the functions those commands run, listed by `link/order-symbols.py`, laid out together
//!   at the start of `.text`, so their pages fault in a few 64 KB runs instead of one
//!   fault per function scattered over 20 MB. Names the file lists that the binary no
//!   longer has are skipped; a test says when too many are.
//!
//! `pipeline --version` prints which of them the binary got (`PIPELINE_LINK_TEXT`).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The libraries rustc asks for (std's and the `libc` crate's `-l` names) and the static
/// archive each is replaced by: `c` brings GCC's support archives into its group, the
/// others are glibc's (mostly empty) archives of the same name.
const SHADOWED: &[(&str, &[&str])] = &[
    ("c", &["c", "gcc_eh", "gcc"]),
    ("m", &["m"]),
    ("gcc_s", &["gcc_eh"]),
    ("pthread", &["pthread"]),
    ("dl", &["dl"]),
    ("rt", &["rt"]),
    ("util", &["util"]),
];

/// Emits the link arguments of the `pipeline` binary; returns the text `--version` shows.
pub fn configure() -> String {
    println!("cargo:rerun-if-env-changed=PIPELINE_LINK");
    let env = |k: &str| std::env::var(k).unwrap_or_default();
    if env("CARGO_CFG_TARGET_OS") != "linux" || env("CARGO_CFG_TARGET_ENV") != "gnu" {
        return "default".to_string();
    }
    println!("cargo:rustc-link-arg-bins=-no-pie");
    // A linker named by the builder may not take lld's or GNU ld's options: leave it be.
    let flags = env("CARGO_ENCODED_RUSTFLAGS");
    let own_linker = !env("RUSTC_LINKER").is_empty()
        || flags.contains("linker")
        || flags.contains("link-self-contained");
    let mut parts = vec!["position-dependent"];
    if !own_linker && env("PIPELINE_LINK") != "dynamic" && link_static() {
        parts.push("static");
    } else {
        link_dynamic_libraries();
        parts.push("dynamic");
    }
    if !own_linker && env("CARGO_CFG_TARGET_ARCH") == "x86_64" && order_startup_code() {
        parts.push("startup code first");
    }
    parts.join(", ")
}

/// The dynamic link's library order (what the static link makes moot).
fn link_dynamic_libraries() {
    // `libc` named first among the libraries (before std's `-lgcc_s … -lm … -lc`), so
    // that the loader finds most of the binary's 173 symbols in the first library it
    // searches: about 25 k of its 0.30 M instructions at start. Which library a symbol
    // comes from does not change (libc defines none of `libgcc_s`'s; the few math
    // functions both export are glibc's same code).
    println!("cargo:rustc-link-lib=dylib=c");
    // The unwinder linked in from GCC's static `libgcc_eh.a` (what `-static-libgcc`
    // does for C; rustc names `-lgcc_s` itself, so the flag would not apply): named
    // before std's libraries, it defines the `_Unwind_*` functions std calls, and
    // `--as-needed` then drops `libgcc_s.so.1`, the only thing the binary took from it.
    // Loading that library cost every command an open, four maps and its relocations,
    // and its constructor (`__cpu_indicator_init`) a dozen `cpuid` instructions, each a
    // trap to the hypervisor on a virtual machine (about 6 µs here): 0.15 ms of CPU of
    // every process. Panics unwind, are caught and end with code 101 as before (the
    // unwinder is the same code, linked statically).
    println!("cargo:rustc-link-lib=static:-bundle=gcc_eh");
}

/// Writes the linker scripts that put the static archives in place of the libraries
/// rustc names, and points the binaries' link at them; false (nothing emitted) when an
/// archive is missing (glibc's static archives are a separate package on some systems).
fn link_static() -> bool {
    let Some(out) = std::env::var_os("OUT_DIR") else {
        return false;
    };
    let dir = PathBuf::from(out).join("static-libs");
    let mut scripts = Vec::new();
    for (name, archives) in SHADOWED {
        let mut paths = Vec::new();
        for a in *archives {
            match archive_path(a) {
                Some(p) => paths.push(p),
                None => return false,
            }
        }
        let list: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        let text = format!(
            "/* written by build.rs (link/mod.rs) */\nGROUP ( {} )\n",
            list.join(" ")
        );
        scripts.push((format!("lib{name}.so"), text));
    }
    if std::fs::create_dir_all(&dir).is_err() {
        return false;
    }
    for (file, text) in &scripts {
        if std::fs::write(dir.join(file), text).is_err() {
            return false;
        }
    }
    // `-L` applies to every `-l` wherever it stands, and the driver searches the folders
    // given before its own: rustc's `-lc` finds the script first.
    println!("cargo:rustc-link-arg-bins=-L{}", dir.display());
    println!("cargo:rustc-link-arg-bins=-Wl,--no-dynamic-linker");
    true
}

/// Where the C compiler (rustc's link driver, `cc`) finds `lib{name}.a`, if it does: it
/// prints the bare name when it does not.
fn archive_path(name: &str) -> Option<PathBuf> {
    let file = format!("lib{name}.a");
    let out = Command::new("cc")
        .arg(format!("-print-file-name={file}"))
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    let path = Path::new(text.trim());
    (out.status.success() && path.is_absolute() && path.is_file()).then(|| path.to_path_buf())
}

/// Passes `link/startup-symbols.txt` to lld when rustc links with lld (its own `rust-lld`,
/// the default on x86-64 Linux since Rust 1.90); false when it does not or the file is
/// missing.
fn order_startup_code() -> bool {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("link")
        .join("startup-symbols.txt");
    println!("cargo:rerun-if-changed={}", file.display());
    if !file.is_file() || !rustc_links_with_lld() {
        return false;
    }
    println!(
        "cargo:rustc-link-arg-bins=-Wl,--symbol-ordering-file={}",
        file.display()
    );
    // Names the file lists that this build does not have are expected (the file is made
    // from one build); the test `link_order` says when too many are.
    println!("cargo:rustc-link-arg-bins=-Wl,--no-warn-symbol-ordering");
    true
}

/// Whether the rustc building this links with its bundled lld by default (1.90 or later).
fn rustc_links_with_lld() -> bool {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_string());
    let Ok(out) = Command::new(rustc).arg("-vV").output() else {
        return false;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let Some(release) = text.lines().find_map(|l| l.strip_prefix("release: ")) else {
        return false;
    };
    let mut nums = release
        .split(['.', '-'])
        .map(|n| n.parse::<u32>().unwrap_or(0));
    let (major, minor) = (nums.next().unwrap_or(0), nums.next().unwrap_or(0));
    (major, minor) >= (1, 90)
}

//! Writes that could destroy or expose something, on the real binary in temp workspaces:
//! `archive -o` never replaces the workspace's own files (nor, without --force, any file);
//! file inputs stay inside the workspace unless allowed, and errors never quote an input;
//! every file written respects the umask; `gc` reads only the pipeline's own locks; an
//! interrupted `verify --rerun` leaves no temporary store; a corrupt published object is
//! recomputed in the same run; a closed stdout pipe never makes a command panic.

use crate::common::{basic, workspace};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::Command;

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// The binary's path, for the shell commands that run it.
fn bin() -> String {
    crate::common::pipeline().path().display().to_string()
}

/// Every file below `dir`, relative to it, sorted.
fn files_below(dir: &Path) -> Vec<PathBuf> {
    testsupport::files::files_below(dir)
        .into_iter()
        .map(|f| f.strip_prefix(dir).unwrap().to_path_buf())
        .collect()
}

fn mode(path: &Path) -> u32 {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o777
}

#[test]
fn archive_never_overwrites_the_workspace_and_other_files_only_with_force() {
    let w = basic();
    w.ok(&["run", "-q"]);
    let pipeline = w.read("pipeline.yaml");
    let lock = w.read("pipeline.lock");
    let input = w.read("data/offset.json");
    let result = w.read("results/base/metrics.json");
    let object = w.objects()[0].clone();
    let object_rel = object.strip_prefix(w.path()).unwrap().display().to_string();
    // The workspace's own files: refused, with or without --force.
    for target in [
        "pipeline.yaml",
        "pipeline.lock",
        "data/offset.json",
        "./data/../data/offset.json",
        "results/base/metrics.json",
        object_rel.as_str(),
        "artifacts/new.mcap",
    ] {
        for force in [false, true] {
            let mut args = vec!["archive", "-q", "-o", target];
            if force {
                args.push("--force");
            }
            let r = w.expect(&args, 2);
            assert!(
                r.stderr.contains("refusing to write the archive there"),
                "{target}: {}",
                r.stderr
            );
        }
    }
    assert_eq!(w.read("pipeline.yaml"), pipeline);
    assert_eq!(w.read("pipeline.lock"), lock);
    assert_eq!(w.read("data/offset.json"), input);
    assert_eq!(w.read("results/base/metrics.json"), result);
    assert!(!w.file("artifacts/new.mcap").exists());
    let d = object.file_name().unwrap().to_string_lossy().into_owned();
    let prefix = object
        .parent()
        .unwrap()
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let bytes = std::fs::read(&object).unwrap();
    assert_eq!(
        blake3::hash(&bytes).to_hex().to_string(),
        format!("{prefix}{d}"),
        "the store object is intact"
    );

    // Any other existing file: only with --force.
    w.write("notes.txt", "my notes\n");
    let r = w.expect(&["archive", "-q", "-o", "notes.txt"], 2);
    assert!(r.stderr.contains("add --force"), "{}", r.stderr);
    assert_eq!(w.read("notes.txt"), "my notes\n");
    w.ok(&["archive", "-q", "-o", "notes.txt", "--force"]);
    assert!(
        std::fs::read(w.file("notes.txt"))
            .unwrap()
            .starts_with(MCAP_MAGIC)
    );
    // A new file is written; an earlier archive at -o is not replaced without --force.
    w.ok(&["archive", "-q", "-o", "run.mcap"]);
    w.expect(&["archive", "-q", "-o", "run.mcap"], 2);
    // The default path replaces its previous archive, but not a file that is not one.
    w.ok(&["archive", "-q"]);
    w.ok(&["archive", "-q"]);
    w.write("pipeline.mcap", "not an archive\n");
    let r = w.expect(&["archive", "-q"], 2);
    assert!(
        r.stderr.contains("not a previous run archive"),
        "{}",
        r.stderr
    );
    assert_eq!(w.read("pipeline.mcap"), "not an archive\n");
}

#[test]
fn inputs_outside_the_workspace_need_consent_and_errors_never_quote_them() {
    let outside = tempfile::tempdir().unwrap();
    let secret = outside.path().join("offset.json");
    std::fs::write(&secret, "[7, 8, 9]\n").unwrap();
    let w = basic();
    let set = format!("params.offset_file={}", secret.display());
    // An absolute path, a `../` path and a symlink out of the workspace: all refused.
    std::os::unix::fs::symlink(&secret, w.file("data/link.json")).unwrap();
    // Both temp directories are in the same parent: `../X/offset.json` leaves the workspace.
    assert_eq!(w.path().parent(), outside.path().parent());
    let dotdot = format!(
        "params.offset_file=../{}/offset.json",
        outside.path().file_name().unwrap().to_string_lossy()
    );
    for s in [
        set.as_str(),
        dotdot.as_str(),
        "params.offset_file=data/link.json",
    ] {
        let r = w.expect(&["run", "-q", "--set", s], 2);
        assert!(
            r.stderr.contains("is outside the workspace")
                && r.stderr.contains("--allow-outside")
                && r.stderr.contains("allow_paths:"),
            "{s}: {}",
            r.stderr
        );
        assert!(!r.stderr.contains("7, 8, 9"), "{}", r.stderr);
    }
    // With the flag the run reads it, and archive embeds it only with the flag too.
    w.ok(&["run", "-q", "--set", &set, "--allow-outside"]);
    let r = w.expect(&["archive", "-q", "--set", &set, "-o", "out.mcap"], 2);
    assert!(
        r.stderr.contains("is outside the workspace"),
        "{}",
        r.stderr
    );
    assert!(!w.file("out.mcap").exists());
    w.ok(&[
        "archive",
        "-q",
        "--set",
        &set,
        "-o",
        "out.mcap",
        "--allow-outside",
    ]);
    let v = w.ok(&["inspect", "out.mcap", "--json"]).json();
    assert_eq!(v["inputs"][0]["path"], secret.display().to_string());

    // A pipeline file may declare the places it reads outside the workspace.
    let declared = workspace(&format!(
        "allow_paths: [{}]\n{}",
        outside.path().display(),
        crate::common::BASIC
    ));
    declared.ok(&["run", "-q", "--set", &set]);
    let bad = workspace(&format!("allow_paths: ['']\n{}", crate::common::BASIC));
    let r = bad.expect(&["status"], 2);
    assert!(
        r.stderr.contains("pipeline.yaml:1:") && r.stderr.contains("allow_paths: an empty path"),
        "{}",
        r.stderr
    );
}

#[test]
fn parse_errors_name_the_line_and_never_quote_the_input() {
    let root = tempfile::tempdir().unwrap();
    let pipeline = crate::common::pipeline();
    pipeline.expect(root.path(), &["init", "ws"], 0);
    let ws = root.path().join("ws");
    std::fs::write(
        ws.join("datasets/bad.yaml"),
        "token: TOPSECRET-1\npassword: TOPSECRET-2\n  nested: [TOPSECRET-3\n",
    )
    .unwrap();
    let args = ["run", "trials", "--set", "params.world=datasets/bad.yaml"];
    let err = pipeline.expect(&ws, &args, 1).stderr;
    assert!(err.contains("line 1") || err.contains("line 3"), "{err}");
    assert!(!err.contains("TOPSECRET"), "{err}");
}

#[test]
fn every_file_written_follows_the_umask() {
    for (umask, want) in [("022", 0o644), ("077", 0o600)] {
        let w = basic();
        let own: Vec<PathBuf> = files_below(w.path());
        let out = Command::new("sh")
            .current_dir(w.path())
            .env("PIPELINE_TEST_KINDS", "1")
            .arg("-c")
            .arg(format!(
                "umask {umask} && '{b}' run -q && '{b}' run -q --set seed=5 && '{b}' archive -q \
                 && '{b}' archive -q -o copy.mcap",
                b = bin()
            ))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let written: Vec<PathBuf> = files_below(w.path())
            .into_iter()
            .filter(|f| !own.contains(f))
            .collect();
        for needed in [
            "pipeline.lock",
            "pipeline.mcap",
            "copy.mcap",
            "results/base/metrics.json",
            "experiments/seed=5/pipeline.lock",
        ] {
            assert!(written.contains(&PathBuf::from(needed)), "{needed}");
        }
        assert!(written.iter().any(|f| f.starts_with("artifacts/objects")));
        for f in &written {
            assert_eq!(
                mode(&w.path().join(f)),
                want,
                "umask {umask}: {}",
                f.display()
            );
        }
    }
}

#[test]
fn gc_reads_only_the_pipelines_own_locks() {
    let w = basic();
    w.ok(&["run", "-q"]);
    w.ok(&["run", "-q", "--set", "seed=9"]);
    let cargo_lock = "# This file is automatically @generated by Cargo.\n# It is not intended for manual editing.\nversion = 4\n\n[[package]]\nname = \"x\"\n";
    w.write("Cargo.lock", cargo_lock);
    w.write("experiments/seed=9/yarn.lock", "lockfileVersion 1\n");
    let before = w.objects().len();
    let r = w.ok(&["gc", "--json"]);
    let v = r.json();
    let locks: Vec<&str> = v["locks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert_eq!(locks, ["experiments/seed=9/pipeline.lock", "pipeline.lock"]);
    assert_eq!(v["objects_removed"], 0);
    assert_eq!(w.objects().len(), before);
    assert_eq!(w.read("Cargo.lock"), cargo_lock, "left alone");
    assert!(!r.stderr.contains("Cargo.lock"), "{}", r.stderr);
    // The lock of a pipeline file since removed still protects what it refers to (it starts
    // with the pipeline's lock header); a damaged own lock still stops gc.
    std::fs::copy(w.file("pipeline.lock"), w.file("old.lock")).unwrap();
    let v = w.ok(&["gc", "--json", "--dry-run"]).json();
    assert!(
        v["locks"]
            .as_array()
            .unwrap()
            .iter()
            .any(|l| l == "old.lock"),
        "{v}"
    );
    w.write("pipeline.lock", "stages: [oops\n");
    let r = w.expect(&["gc"], 1);
    assert!(r.stderr.contains("pipeline.lock"), "{}", r.stderr);
    assert_eq!(w.objects().len(), before);
}

#[test]
fn an_interrupted_verify_rerun_removes_its_temporary_store() {
    let w = workspace(
        "version: 1\nseed: 1\nstages:\n  slow:\n    uses: command\n    shell: true\n    run: \"sleep 4; echo done > {outputs.o}\"\n    outputs: {o: o.txt}\n",
    );
    w.ok(&["run", "-q"]);
    let tmp = tempfile::tempdir().unwrap();
    let ours = |prefix: &str| -> Vec<String> {
        std::fs::read_dir(tmp.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(prefix))
            .collect()
    };
    for signal in [libc::SIGINT, libc::SIGTERM] {
        let mut child = w
            .cmd(&["verify", "--rerun", "-q"])
            .env("TMPDIR", tmp.path())
            .spawn()
            .unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while ours("pipeline-command-").is_empty() {
            assert!(
                std::time::Instant::now() < deadline,
                "the rerun never started its stage"
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert_eq!(ours("pipeline-verify-").len(), 1);
        // SAFETY: kill(2) on the child we spawned.
        unsafe {
            libc::kill(child.id() as i32, signal);
        }
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130), "{status:?}");
        assert_eq!(
            ours("pipeline-"),
            Vec::<String>::new(),
            "signal {signal} left temporary directories"
        );
    }
}

#[test]
fn a_corrupt_published_object_is_recomputed_in_the_same_run() {
    let w = basic();
    w.ok(&["run", "-q"]);
    let published = w.read("results/total/combined.json");
    let hex = blake3::hash(published.as_bytes()).to_hex().to_string();
    let object = w.file(&format!("artifacts/objects/{}/{}", &hex[..2], &hex[2..]));
    // Bit rot: one byte flipped in place, size and modification time unchanged, so that no
    // cheap check can tell; and the results/ copy is gone.
    let meta = std::fs::metadata(&object).unwrap();
    let mtime = meta.modified().unwrap();
    let mut perms = meta.permissions();
    perms.set_mode(0o644);
    std::fs::set_permissions(&object, perms).unwrap();
    let mut bytes = std::fs::read(&object).unwrap();
    bytes[1] ^= 0x01;
    std::fs::write(&object, &bytes).unwrap();
    std::fs::File::options()
        .write(true)
        .open(&object)
        .unwrap()
        .set_modified(mtime)
        .unwrap();
    std::fs::remove_file(w.file("results/total/combined.json")).unwrap();

    let r = w.ok(&["run"]);
    assert!(r.stderr.contains("corrupt"), "{}", r.stderr);
    assert_eq!(w.read("results/total/combined.json"), published);
    assert_eq!(
        blake3::hash(&std::fs::read(&object).unwrap())
            .to_hex()
            .to_string(),
        hex,
        "the object is recomputed"
    );
    assert!(
        w.file(&format!("artifacts/corrupt/{hex}")).exists(),
        "quarantined"
    );
    w.ok(&["verify"]);
}

#[test]
fn no_command_panics_on_a_closed_stdout_pipe() {
    let w = basic();
    w.ok(&["run", "-q"]);
    w.ok(&["run", "-q", "--set", "seed=4"]);
    for args in [
        &["status"][..],
        &["status", "--json"],
        &["kinds"],
        &["dag"],
        &["dag", "--format", "json"],
        &["show", "base.vector"],
        &["exp", "list"],
        &["metrics"],
        &["--help"],
        &["run", "--json"],
    ] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader); // every write to stdout fails with EPIPE
        let out = w.cmd(args).stdout(writer).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_ne!(out.status.code(), Some(101), "{args:?}: {stderr}");
        // Either ended by SIGPIPE, quietly, or done before writing anything.
        use std::os::unix::process::ExitStatusExt;
        assert!(
            out.status.signal() == Some(libc::SIGPIPE) || out.status.success(),
            "{args:?}: {:?} {stderr}",
            out.status
        );
    }
}

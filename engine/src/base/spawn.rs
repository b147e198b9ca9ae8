//! Starting a `command` stage's child with `posix_spawn`: a vfork, in which the parent's
//! memory is neither copied nor mapped again.
//!
//! std's `Command` does the same only where it finds glibc's
//! `posix_spawn_file_actions_addchdir_np` (and the glibc version) at run time through
//! `dlsym`, which fails in a statically linked binary (`link/mod.rs`): there it forks, and a
//! fork copies the page tables of the whole process for every stage (a forced 200-stage run
//! took 24 % more CPU). [`ChildSpec`] asks for what a stage needs (program, `argv[0]`,
//! arguments, an environment of exactly the variables given, a working directory, a process
//! group of its own, three descriptors) and calls `posix_spawn` directly. As std does, the
//! child starts with no signal blocked and `SIGPIPE` at its default (Rust ignores it in the
//! parent), and a program named without a `/` is looked up on the child's own `PATH`.
//! Elsewhere than Linux with glibc the spec is handed to std's `Command`.

use std::collections::BTreeMap;
use std::ffi::{OsStr, OsString};
use std::os::fd::RawFd;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

/// What to start: built like std's `Command`, started by [`ChildSpec::spawn`].
#[derive(Debug, Clone)]
pub struct ChildSpec {
    program: OsString,
    arg0: OsString,
    args: Vec<OsString>,
    /// The whole environment of the child (nothing is inherited).
    env: BTreeMap<OsString, OsString>,
    cwd: Option<PathBuf>,
    own_group: bool,
}

impl ChildSpec {
    /// `program` with no arguments, an empty environment, this process's directory.
    pub fn new(program: impl AsRef<OsStr>) -> ChildSpec {
        let program = program.as_ref().to_os_string();
        ChildSpec {
            arg0: program.clone(),
            program,
            args: Vec::new(),
            env: BTreeMap::new(),
            cwd: None,
            own_group: false,
        }
    }

    /// The child's `argv[0]` (by default the program as given).
    pub fn arg0(&mut self, arg0: impl AsRef<OsStr>) -> &mut ChildSpec {
        self.arg0 = arg0.as_ref().to_os_string();
        self
    }

    pub fn args<I, S>(&mut self, args: I) -> &mut ChildSpec
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        self.args
            .extend(args.into_iter().map(|a| a.as_ref().to_os_string()));
        self
    }

    /// Sets a variable of the child's environment (a later value replaces an earlier one).
    pub fn env(&mut self, key: impl AsRef<OsStr>, value: impl AsRef<OsStr>) -> &mut ChildSpec {
        self.env
            .insert(key.as_ref().to_os_string(), value.as_ref().to_os_string());
        self
    }

    pub fn current_dir(&mut self, dir: impl AsRef<Path>) -> &mut ChildSpec {
        self.cwd = Some(dir.as_ref().to_path_buf());
        self
    }

    /// The child leads a new process group (its id is the child's).
    pub fn own_process_group(&mut self) -> &mut ChildSpec {
        self.own_group = true;
        self
    }

    /// The file to execute: the program as given if it names a path (relative ones from the
    /// child's directory), else the first executable file of that name on the child's
    /// `PATH`, as the child's own search would find it.
    fn executable(&self) -> std::io::Result<OsString> {
        use std::os::unix::ffi::OsStrExt;
        if self.program.as_bytes().contains(&b'/') {
            return Ok(self.program.clone());
        }
        let path = self
            .env
            .get(OsStr::new("PATH"))
            .cloned()
            .unwrap_or_default();
        for dir in std::env::split_paths(&path) {
            let candidate = dir.join(&self.program);
            if is_executable_file(&candidate) {
                return Ok(candidate.into_os_string());
            }
        }
        Err(std::io::Error::from_raw_os_error(libc::ENOENT))
    }

    /// Starts the child with `stdin`, `stdout` and `stderr` as its descriptors 0, 1 and 2
    /// (the caller's stay open in the caller).
    pub fn spawn(&self, stdin: RawFd, stdout: RawFd, stderr: RawFd) -> std::io::Result<Spawned> {
        let file = self.executable()?;
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            posix::spawn(self, &file, [stdin, stdout, stderr]).map(|pid| Spawned {
                handle: Handle::Pid(pid),
            })
        }
        #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
        {
            self.spawn_std(&file, [stdin, stdout, stderr])
        }
    }

    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    fn spawn_std(&self, file: &OsStr, fds: [RawFd; 3]) -> std::io::Result<Spawned> {
        use std::os::fd::{BorrowedFd, OwnedFd};
        let stdio = |fd: RawFd| -> std::io::Result<std::process::Stdio> {
            // SAFETY: the caller's descriptor is open for the duration of this call.
            let owned: OwnedFd = unsafe { BorrowedFd::borrow_raw(fd) }.try_clone_to_owned()?;
            Ok(owned.into())
        };
        let mut cmd = std::process::Command::new(file);
        std::os::unix::process::CommandExt::arg0(&mut cmd, &self.arg0);
        cmd.args(&self.args).env_clear().envs(&self.env);
        if let Some(d) = &self.cwd {
            cmd.current_dir(d);
        }
        if self.own_group {
            std::os::unix::process::CommandExt::process_group(&mut cmd, 0);
        }
        cmd.stdin(stdio(fds[0])?)
            .stdout(stdio(fds[1])?)
            .stderr(stdio(fds[2])?);
        Ok(Spawned {
            handle: Handle::Std(cmd.spawn()?),
        })
    }
}

/// Whether `path` is a file with an execute bit (one a `PATH` search would run; it passes
/// over one without).
pub fn is_executable_file(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(path).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

/// A started child, not yet reaped.
#[derive(Debug)]
pub struct Spawned {
    handle: Handle,
}

#[derive(Debug)]
enum Handle {
    #[cfg_attr(not(all(target_os = "linux", target_env = "gnu")), allow(dead_code))]
    Pid(i32),
    #[cfg_attr(all(target_os = "linux", target_env = "gnu"), allow(dead_code))]
    Std(std::process::Child),
}

impl Spawned {
    pub fn id(&self) -> u32 {
        match &self.handle {
            Handle::Pid(p) => *p as u32,
            Handle::Std(c) => c.id(),
        }
    }

    /// Waits for the child to exit and reaps it.
    pub fn wait(&mut self) -> std::io::Result<ExitStatus> {
        match &mut self.handle {
            Handle::Pid(pid) => loop {
                let mut status = 0;
                // SAFETY: waitpid(2) on our own child, with a valid status pointer.
                let r = unsafe { libc::waitpid(*pid, &mut status, 0) };
                if r == *pid {
                    use std::os::unix::process::ExitStatusExt;
                    return Ok(ExitStatus::from_raw(status));
                }
                let e = std::io::Error::last_os_error();
                if e.kind() != std::io::ErrorKind::Interrupted {
                    return Err(e);
                }
            },
            Handle::Std(c) => c.wait(),
        }
    }
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
mod posix {
    use super::ChildSpec;
    use std::ffi::{CString, OsStr};
    use std::os::fd::RawFd;
    use std::os::unix::ffi::OsStrExt;

    fn c_string(s: &OsStr) -> std::io::Result<CString> {
        CString::new(s.as_bytes()).map_err(|_| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "an argument or variable contains a NUL byte",
            )
        })
    }

    /// `rc` of a posix_spawn function as a result (they return the error number).
    fn check(rc: libc::c_int) -> std::io::Result<()> {
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::from_raw_os_error(rc))
        }
    }

    /// The file actions and attributes of one spawn, destroyed when dropped.
    struct Setup {
        actions: libc::posix_spawn_file_actions_t,
        attrs: libc::posix_spawnattr_t,
    }

    impl Drop for Setup {
        fn drop(&mut self) {
            // SAFETY: both were initialised by `Setup::new` and are destroyed once, here.
            unsafe {
                libc::posix_spawn_file_actions_destroy(&mut self.actions);
                libc::posix_spawnattr_destroy(&mut self.attrs);
            }
        }
    }

    impl Setup {
        fn new(
            spec: &ChildSpec,
            cwd: Option<&CString>,
            fds: [RawFd; 3],
        ) -> std::io::Result<Box<Setup>> {
            // SAFETY: zeroed structures initialised by their init functions before any other
            // use; the Box keeps their addresses fixed (glibc keeps pointers into them).
            unsafe {
                let mut s: Box<Setup> = Box::new(std::mem::zeroed());
                check(libc::posix_spawn_file_actions_init(&mut s.actions))?;
                if let Err(e) = check(libc::posix_spawnattr_init(&mut s.attrs)) {
                    libc::posix_spawn_file_actions_destroy(&mut s.actions);
                    std::mem::forget(s);
                    return Err(e);
                }
                for (target, fd) in fds.into_iter().enumerate() {
                    check(libc::posix_spawn_file_actions_adddup2(
                        &mut s.actions,
                        fd,
                        target as libc::c_int,
                    ))?;
                }
                if let Some(dir) = cwd {
                    check(libc::posix_spawn_file_actions_addchdir_np(
                        &mut s.actions,
                        dir.as_ptr(),
                    ))?;
                }
                let mut none: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut none);
                check(libc::posix_spawnattr_setsigmask(&mut s.attrs, &none))?;
                let mut default: libc::sigset_t = std::mem::zeroed();
                libc::sigemptyset(&mut default);
                libc::sigaddset(&mut default, libc::SIGPIPE);
                check(libc::posix_spawnattr_setsigdefault(&mut s.attrs, &default))?;
                let mut flags = libc::POSIX_SPAWN_SETSIGMASK | libc::POSIX_SPAWN_SETSIGDEF;
                if spec.own_group {
                    check(libc::posix_spawnattr_setpgroup(&mut s.attrs, 0))?;
                    flags |= libc::POSIX_SPAWN_SETPGROUP;
                }
                check(libc::posix_spawnattr_setflags(
                    &mut s.attrs,
                    flags as libc::c_short,
                ))?;
                Ok(s)
            }
        }
    }

    /// Starts `file` as `spec` says; the child's process id.
    pub(super) fn spawn(spec: &ChildSpec, file: &OsStr, fds: [RawFd; 3]) -> std::io::Result<i32> {
        let path = c_string(file)?;
        let mut argv = vec![c_string(&spec.arg0)?];
        for a in &spec.args {
            argv.push(c_string(a)?);
        }
        let mut envp = Vec::with_capacity(spec.env.len());
        for (k, v) in &spec.env {
            let mut kv = k.as_bytes().to_vec();
            kv.push(b'=');
            kv.extend_from_slice(v.as_bytes());
            envp.push(c_string(OsStr::from_bytes(&kv))?);
        }
        let cwd = spec
            .cwd
            .as_ref()
            .map(|d| c_string(d.as_os_str()))
            .transpose()?;
        let setup = Setup::new(spec, cwd.as_ref(), fds)?;
        let argv_ptrs: Vec<*mut libc::c_char> = argv
            .iter()
            .map(|a| a.as_ptr() as *mut libc::c_char)
            .chain(std::iter::once(std::ptr::null_mut()))
            .collect();
        let envp_ptrs: Vec<*mut libc::c_char> = envp
            .iter()
            .map(|a| a.as_ptr() as *mut libc::c_char)
            .chain(std::iter::once(std::ptr::null_mut()))
            .collect();
        let mut pid: libc::pid_t = 0;
        // SAFETY: every pointer is to a NUL-terminated string or a NULL-ended array that
        // outlives the call; the setup was initialised above.
        check(unsafe {
            libc::posix_spawn(
                &mut pid,
                path.as_ptr(),
                &setup.actions,
                &setup.attrs,
                argv_ptrs.as_ptr(),
                envp_ptrs.as_ptr(),
            )
        })?;
        Ok(pid)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;
    use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};

    /// Runs `spec` with stdout and stderr to pipes; (status, stdout, stderr).
    fn run(spec: &ChildSpec) -> (ExitStatus, String, String) {
        let null = std::fs::File::open("/dev/null").unwrap();
        let (mut out_r, out_w) = pipe();
        let (mut err_r, err_w) = pipe();
        let mut child = spec
            .spawn(null.as_raw_fd(), out_w.as_raw_fd(), err_w.as_raw_fd())
            .unwrap();
        drop((out_w, err_w));
        let (mut out, mut err) = (String::new(), String::new());
        out_r.read_to_string(&mut out).unwrap();
        err_r.read_to_string(&mut err).unwrap();
        (child.wait().unwrap(), out, err)
    }

    fn pipe() -> (std::fs::File, OwnedFd) {
        let mut ends = [0; 2];
        assert_eq!(
            unsafe { libc::pipe2(ends.as_mut_ptr(), libc::O_CLOEXEC) },
            0
        );
        unsafe {
            (
                std::fs::File::from_raw_fd(ends[0]),
                OwnedFd::from_raw_fd(ends[1]),
            )
        }
    }

    #[test]
    fn the_child_gets_exactly_its_arguments_environment_and_directory() {
        let dir = tempfile::tempdir().unwrap();
        let mut spec = ChildSpec::new("/bin/sh");
        spec.arg0("custom0")
            .args([
                "-c",
                "echo \"$(tr '\\0' '\\n' < /proc/$$/cmdline | head -n 1)|$0|$1|$(pwd -P)\"; env | sort",
                "zero",
                "one two",
            ])
            .env("PATH", "/usr/bin:/bin")
            .env("A", "1")
            .env("A", "2")
            .current_dir(dir.path());
        let (status, out, err) = run(&spec);
        assert!(status.success(), "{err}");
        let mut lines = out.lines();
        let here = std::fs::canonicalize(dir.path()).unwrap();
        assert_eq!(
            lines.next().unwrap(),
            format!("custom0|zero|one two|{}", here.display())
        );
        // `sh` itself adds PWD (and may add SHLVL, _); nothing else is inherited.
        let vars: Vec<&str> = lines
            .filter(|l| !l.starts_with("PWD=") && !l.starts_with("SHLVL=") && !l.starts_with("_="))
            .collect();
        assert_eq!(vars, ["A=2", "PATH=/usr/bin:/bin"]);
    }

    #[test]
    fn a_bare_name_is_found_on_the_childs_path_not_this_process() {
        let dir = tempfile::tempdir().unwrap();
        let script = dir.path().join("hello-from-path");
        std::fs::write(&script, "#!/bin/sh\necho found\n").unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
        let mut spec = ChildSpec::new("hello-from-path");
        spec.env("PATH", format!("/nonexistent:{}", dir.path().display()));
        let (status, out, _) = run(&spec);
        assert!(status.success());
        assert_eq!(out, "found\n");
        let mut missing = ChildSpec::new("hello-from-path");
        missing.env("PATH", "/nonexistent");
        let null = std::fs::File::open("/dev/null").unwrap();
        let fd = null.as_raw_fd();
        let e = missing.spawn(fd, fd, fd).unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
        let e = ChildSpec::new("/nonexistent/prog")
            .spawn(fd, fd, fd)
            .unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound, "{e}");
    }

    #[test]
    fn sigpipe_is_at_its_default_and_the_child_leads_its_own_group() {
        // With SIGPIPE ignored (as in this test process), `yes` would fail with EPIPE and
        // complain on stderr; at its default it dies of the signal quietly.
        let mut spec = ChildSpec::new("/bin/sh");
        spec.args([
            "-c",
            "yes | head -n 1; cut -d' ' -f5 /proc/$$/stat; echo $$",
        ])
        .env("PATH", "/usr/bin:/bin")
        .own_process_group();
        let (status, out, err) = run(&spec);
        assert!(status.success(), "{err}");
        assert_eq!(err, "");
        let lines: Vec<&str> = out.lines().collect();
        assert_eq!(lines[0], "y");
        assert_eq!(
            lines[1], lines[2],
            "process group {} of shell {}",
            lines[1], lines[2]
        );
        let code = {
            let mut s = ChildSpec::new("/bin/sh");
            s.args(["-c", "exit 7"]);
            run(&s).0.code()
        };
        assert_eq!(code, Some(7));
    }
}

//! Programs a kind runs (an input marked [`InputSpec::program`](super::InputSpec)): the
//! system directories they may come from without being confined to the workspace
//! ([`SYSTEM_PATH`], [`is_system_program`]). The planner confines every other program like a
//! file input, and run archives never carry a system program.

use std::path::Path;

/// The system directories of `PATH`: where a program is looked up by its bare name, and the
/// `PATH` a `command` stage sees.
pub const SYSTEM_PATH: &str = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin";

/// Whether `path` is a program in one of the system directories of [`SYSTEM_PATH`] (named by
/// its path in that directory, without `.` or `..`): such a program may be run from
/// anywhere, and is never carried in a run archive (it belongs to the machine, not to the
/// pipeline).
pub fn is_system_program(path: &Path) -> bool {
    use std::path::Component;
    if !path.is_absolute()
        || path
            .components()
            .any(|c| matches!(c, Component::ParentDir | Component::CurDir))
    {
        return false;
    }
    path.parent()
        .is_some_and(|dir| SYSTEM_PATH.split(':').any(|d| Path::new(d) == dir))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_programs_are_named_in_a_path_directory() {
        assert!(is_system_program(Path::new("/usr/bin/python3")));
        assert!(is_system_program(Path::new("/bin/sh")));
        assert!(!is_system_program(Path::new(
            "/usr/bin/../../root/.ssh/id_rsa"
        )));
        assert!(!is_system_program(Path::new("/home/u/.ssh/id_rsa")));
        assert!(!is_system_program(Path::new("/usr/bin/sub/tool")));
        assert!(!is_system_program(Path::new("usr/bin/python3")));
    }
}

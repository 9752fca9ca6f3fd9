//! Reading a file no other user could have written or replaced: how the
//! coordinator and every agent read the run's configuration
//! (`swarm-agent --config`), which `swarm run` writes into the run's
//! private directory.
//!
//! A file is read only if it is opened without following a symbolic link
//! (`O_NOFOLLOW`), is a regular file owned by this process's effective
//! user and not writable by others (nor by its group, unless that is this
//! process's own effective group, as with a umask of 002 and a group per
//! user), and sits in a directory (not a symbolic link) owned by this user
//! or root that others cannot write to (likewise), or that is sticky
//! (`/tmp`: nobody else may rename or remove the file there). A process of the *same* user can still rewrite
//! it: the README's "Security model" says what that can and cannot do.

use std::fmt;
use std::io::Read;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// A file was not read: the reason names the path and the check.
#[derive(Debug)]
pub struct PrivateFileError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong with it, in words.
    pub reason: String,
}

impl fmt::Display for PrivateFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "refusing to read {}: {}",
            self.path.display(),
            self.reason
        )
    }
}

impl std::error::Error for PrivateFileError {}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

fn egid() -> u32 {
    // SAFETY: getegid has no preconditions and cannot fail.
    unsafe { libc::getegid() }
}

/// Whether a file or directory of `meta` may be written by another user:
/// writable by others, or by a group that is not this process's own.
fn writable_by_others(meta: &std::fs::Metadata) -> bool {
    meta.mode() & 0o002 != 0 || (meta.mode() & 0o020 != 0 && meta.gid() != egid())
}

/// Reads and validates the run's configuration `path` (`--config` of
/// `swarm-agent` and `swarm-coordinator`) after the checks of the module
/// doc; the error is the message of the first check that failed.
pub fn read_config(path: &Path) -> Result<swarm_config::Config, String> {
    let text = read(path, swarm_config::MAX_CONFIG_BYTES).map_err(|e| e.to_string())?;
    let cfg = swarm_config::Config::from_toml_str(&text, &path.display().to_string())
        .map_err(|e| e.to_string())?;
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(cfg)
}

/// Reads `path` as UTF-8 text of at most `max_bytes` bytes after the
/// checks of the module doc.
pub fn read(path: &Path, max_bytes: u64) -> Result<String, PrivateFileError> {
    let fail = |reason: String| PrivateFileError {
        path: path.to_path_buf(),
        reason,
    };
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let dir = std::fs::symlink_metadata(&parent)
        .map_err(|e| fail(format!("its directory {}: {e}", parent.display())))?;
    if dir.file_type().is_symlink() || !dir.is_dir() {
        return Err(fail(format!(
            "its directory {} is a symbolic link or not a directory",
            parent.display()
        )));
    }
    let me = euid();
    if dir.uid() != me && dir.uid() != 0 {
        return Err(fail(format!(
            "its directory {} belongs to user {}, not to this user ({me})",
            parent.display(),
            dir.uid()
        )));
    }
    let sticky = dir.mode() & libc::S_ISVTX != 0;
    if writable_by_others(&dir) && !sticky {
        return Err(fail(format!(
            "its directory {} is writable by other users (mode {:o}): they could replace the file",
            parent.display(),
            dir.mode() & 0o7777
        )));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                fail("it is a symbolic link".into())
            } else {
                fail(e.to_string())
            }
        })?;
    let meta = file.metadata().map_err(|e| fail(e.to_string()))?;
    if !meta.is_file() {
        return Err(fail("not a regular file".into()));
    }
    if meta.uid() != me {
        return Err(fail(format!(
            "it belongs to user {}, not to this user ({me})",
            meta.uid()
        )));
    }
    if writable_by_others(&meta) {
        return Err(fail(format!(
            "it is writable by other users (mode {:o})",
            meta.mode() & 0o7777
        )));
    }
    if meta.len() > max_bytes {
        return Err(fail(format!(
            "{} bytes long, at most {max_bytes} allowed",
            meta.len()
        )));
    }
    let mut bytes = Vec::new();
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(e.to_string()))?;
    if bytes.len() as u64 > max_bytes {
        return Err(fail(format!("longer than {max_bytes} bytes")));
    }
    String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8 text ({e})")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swarm-pf-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir(&d).unwrap();
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700)).unwrap();
        d
    }

    #[test]
    fn reads_a_private_file_and_refuses_links_shared_files_and_dirs() {
        let d = dir("checks");
        let f = d.join("c.toml");
        std::fs::write(&f, "agents = 3\n").unwrap();
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(read(&f, 100).unwrap(), "agents = 3\n");
        assert!(read(&f, 4).unwrap_err().to_string().contains("at most 4"));
        // A symbolic link to it is refused.
        let l = d.join("link.toml");
        std::os::unix::fs::symlink(&f, &l).unwrap();
        let e = read(&l, 100).unwrap_err().to_string();
        assert!(e.contains("symbolic link"), "{e}");
        // Group- or world-writable: refused.
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o666)).unwrap();
        let e = read(&f, 100).unwrap_err().to_string();
        assert!(e.contains("writable by other users"), "{e}");
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o600)).unwrap();
        // In a directory others may write to (not sticky): refused.
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = read(&f, 100).unwrap_err().to_string();
        assert!(e.contains("directory") && e.contains("777"), "{e}");
        // Sticky (like /tmp): accepted.
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o1777)).unwrap();
        assert!(read(&f, 100).is_ok());
        std::fs::remove_dir_all(&d).unwrap();
    }
}

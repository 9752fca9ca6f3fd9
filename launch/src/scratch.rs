//! The run's private directory, and sweeping the leftovers of killed runs.
//!
//! `swarm run` writes the resolved configuration the coordinator and the
//! agents read, and the iceoryx2 configuration for observers, into a
//! directory of its own: `$XDG_RUNTIME_DIR/swarm-RUN_ID/` where that is
//! set (a directory only this user may enter, by the XDG spec; it must be
//! owned by this user with mode 0700 to be used), else
//! `$TMPDIR/swarm-RUN_ID/` (normally `/tmp`). The directory is created
//! exclusively with mode 0700: `mkdir` never follows a symbolic link and
//! fails if the name exists, in which case `swarm-RUN_ID.XXXXXXXX` (random)
//! is tried instead, so a name another user took in advance is never
//! used. Each file in it is created exclusively (`O_CREAT | O_EXCL |
//! O_NOFOLLOW`, mode 0600). At the end the run removes exactly the files
//! and directories it created, never anything else.
//!
//! The directory also holds `owner`: the launcher's pid and start time,
//! the run id and the namespace base. A run whose launcher was SIGKILLed
//! (or whose shared memory an observer still held at the end) leaves its
//! directory and namespace behind; [`sweep`] removes them once the
//! launcher is gone and no process is attached to the namespace any more.
//! Every `swarm run` sweeps at its start, and `swarm clean` does on demand.

use std::fs::{DirBuilder, OpenOptions};
use std::io::{self, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use swarm_ipc::RunNamespace;
use swarm_output::ProcessStamp;

/// The record of who owns a private directory.
pub const OWNER_FILE: &str = "owner";
/// First line of [`OWNER_FILE`].
const OWNER_HEADER: &str = "swarm run private directory";
/// The Zenoh run key `swarm run --transport zenoh` writes when no
/// `--zenoh-key-file` is given.
pub const ZENOH_KEY_FILE: &str = "zenoh.key";
/// The files a run writes into its private directory (besides the
/// owner), in the order they are created; the sweep removes these only.
const RUN_FILES: &[&str] = &[
    "config.toml",
    ZENOH_KEY_FILE,
    "iceoryx2.toml",
    "config/iceoryx2.toml",
];
/// The subdirectories a run creates in it.
const RUN_DIRS: &[&str] = &["config"];

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// A directory only this user may use: a real directory (not a symbolic
/// link), owned by this user, without group or other permissions.
fn is_private_dir(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| {
        m.is_dir() && !m.file_type().is_symlink() && m.uid() == euid() && m.mode() & 0o077 == 0
    })
}

/// Where private directories go: `$XDG_RUNTIME_DIR` if it is set, absolute
/// and private to this user, else the temporary directory.
pub fn base() -> PathBuf {
    if let Some(x) = std::env::var_os("XDG_RUNTIME_DIR") {
        let p = PathBuf::from(x);
        if p.is_absolute() && is_private_dir(&p) {
            return p;
        }
    }
    std::env::temp_dir()
}

/// Every base a sweep looks in: [`base`], and the temporary directory if
/// that differs (a run started in another session may have used it).
pub fn sweep_bases() -> Vec<PathBuf> {
    let mut bases = vec![base()];
    let tmp = std::env::temp_dir();
    if !bases.contains(&tmp) {
        bases.push(tmp);
    }
    bases
}

fn random_suffix() -> u32 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    );
    h.finish() as u32
}

/// A run's private directory (see the module doc).
#[derive(Debug)]
pub struct PrivateDir {
    path: PathBuf,
    /// What the run created in it, in order: (relative path, is a directory).
    created: Vec<(PathBuf, bool)>,
}

impl PrivateDir {
    /// Creates `base/swarm-RUN_ID/` (or `swarm-RUN_ID.XXXXXXXX` if that
    /// name exists) exclusively with mode 0700, and its owner record.
    pub fn create(base: &Path, run_id: &str, ipc_base: &str) -> Result<PrivateDir, String> {
        let mut last = None;
        for attempt in 0..16 {
            let name = if attempt == 0 {
                format!("swarm-{run_id}")
            } else {
                format!("swarm-{run_id}.{:08x}", random_suffix())
            };
            let path = base.join(name);
            match DirBuilder::new().mode(0o700).create(&path) {
                Ok(()) => {
                    // It is ours now (mkdir succeeded); it must also be what we asked for.
                    if !is_private_dir(&path) {
                        let _ = std::fs::remove_dir(&path);
                        return Err(format!(
                            "{} was created but is not a directory private to this user",
                            path.display()
                        ));
                    }
                    let mut dir = PrivateDir {
                        path,
                        created: Vec::new(),
                    };
                    let stamp = ProcessStamp::current()
                        .map(|s| s.to_text())
                        .unwrap_or_else(|| format!("{} 0", std::process::id()));
                    dir.write(
                        OWNER_FILE,
                        &format!(
                            "{OWNER_HEADER}\nlauncher {stamp}\nrun_id {run_id}\nipc_base {ipc_base}\n"
                        ),
                    )
                    .map_err(|e| format!("cannot write {}: {e}", dir.path.join(OWNER_FILE).display()))?;
                    return Ok(dir);
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => last = Some(path),
                Err(e) => return Err(format!("cannot create {}: {e}", path.display())),
            }
        }
        Err(format!(
            "cannot create a private directory for run {run_id} in {}: the names are taken (last tried {})",
            base.display(),
            last.map(|p| p.display().to_string()).unwrap_or_default()
        ))
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Creates the file `rel` exclusively (never through a symbolic link),
    /// mode 0600, with `text`.
    pub fn write(&mut self, rel: &str, text: &str) -> io::Result<PathBuf> {
        let path = self.path.join(rel);
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&path)?;
        self.created.push((PathBuf::from(rel), false));
        f.write_all(text.as_bytes())?;
        Ok(path)
    }

    /// Creates the subdirectory `rel` exclusively, mode 0700.
    pub fn mkdir(&mut self, rel: &str) -> io::Result<PathBuf> {
        let path = self.path.join(rel);
        DirBuilder::new().mode(0o700).create(&path)?;
        self.created.push((PathBuf::from(rel), true));
        Ok(path)
    }

    /// Removes what the run created, newest first, then the directory
    /// itself if it is empty. Returns what could not be removed (e.g. a
    /// file someone else put there, which is left alone).
    pub fn remove(self) -> Vec<String> {
        let mut left = Vec::new();
        for (rel, is_dir) in self.created.iter().rev() {
            let p = self.path.join(rel);
            let r = if *is_dir {
                std::fs::remove_dir(&p)
            } else {
                std::fs::remove_file(&p)
            };
            if let Err(e) = r {
                if e.kind() != io::ErrorKind::NotFound {
                    left.push(format!("{}: {e}", p.display()));
                }
            }
        }
        if let Err(e) = std::fs::remove_dir(&self.path) {
            left.push(format!("{}: {e}", self.path.display()));
        }
        left
    }
}

/// A private directory's owner record.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Owner {
    launcher: ProcessStamp,
    run_id: String,
    ipc_base: String,
}

fn read_owner(dir: &Path) -> Option<Owner> {
    let text = swarm_ipc::private_file::read(&dir.join(OWNER_FILE), 4096).ok()?;
    let mut lines = text.lines();
    if lines.next() != Some(OWNER_HEADER) {
        return None;
    }
    let mut launcher = None;
    let mut run_id = None;
    let mut ipc_base = None;
    for l in lines {
        if let Some(v) = l.strip_prefix("launcher ") {
            launcher = ProcessStamp::parse(v);
        } else if let Some(v) = l.strip_prefix("run_id ") {
            run_id = Some(v.to_string());
        } else if let Some(v) = l.strip_prefix("ipc_base ") {
            ipc_base = Some(v.to_string());
        }
    }
    Some(Owner {
        launcher: launcher?,
        run_id: run_id?,
        ipc_base: ipc_base?,
    })
}

/// What a sweep did.
#[derive(Debug, Default)]
pub struct SweepReport {
    /// Leftovers removed: (private directory, run id).
    pub removed: Vec<(PathBuf, String)>,
    /// Leftovers of gone launchers kept, and why.
    pub kept: Vec<(PathBuf, String)>,
}

/// Removes the leftovers of runs whose launcher is gone: for each private
/// directory in `bases` owned by this user with a readable owner record
/// whose launcher is not running, the run's iceoryx2 namespace (dead
/// nodes, root directory, `/dev/shm` segments) unless a process is still
/// attached to it, then the files the run wrote and the directory. A live
/// run's directory, one without an owner record, or anything not owned by
/// this user is never touched.
pub fn sweep(bases: &[PathBuf]) -> SweepReport {
    let mut report = SweepReport::default();
    for base in bases {
        let Ok(entries) = std::fs::read_dir(base) else {
            continue;
        };
        for e in entries.flatten() {
            if !e.file_name().to_string_lossy().starts_with("swarm-") {
                continue;
            }
            let dir = e.path();
            if !is_private_dir(&dir) {
                continue;
            }
            let Some(owner) = read_owner(&dir) else {
                continue;
            };
            if owner.launcher.is_alive() {
                continue;
            }
            let ns = match RunNamespace::with_base(&owner.run_id, &owner.ipc_base) {
                Ok(ns) => ns,
                Err(e) => {
                    report
                        .kept
                        .push((dir, format!("unreadable owner record: {e}")));
                    continue;
                }
            };
            if let Err(e) = ns.remove_files() {
                report.kept.push((
                    dir,
                    format!("run {}'s shared memory is kept: {e}", owner.run_id),
                ));
                continue;
            }
            for rel in RUN_FILES.iter().rev().copied().chain([OWNER_FILE]) {
                let _ = std::fs::remove_file(dir.join(rel));
            }
            for rel in RUN_DIRS {
                let _ = std::fs::remove_dir(dir.join(rel));
            }
            match std::fs::remove_dir(&dir) {
                Ok(()) => report.removed.push((dir, owner.run_id)),
                Err(e) => report
                    .kept
                    .push((dir, format!("it holds files the run did not write ({e})"))),
            }
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn scratch(tag: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("swarm-scratch-test-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir(&d).unwrap();
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700)).unwrap();
        d
    }

    #[test]
    fn created_exclusively_private_and_removed_to_the_last_own_file() {
        let base = scratch("create");
        // The plain name is taken (by anyone): another name is used, the
        // taken one is not touched.
        std::fs::create_dir(base.join("swarm-r1")).unwrap();
        std::fs::write(base.join("swarm-r1").join("theirs"), "x").unwrap();
        let mut d = PrivateDir::create(&base, "r1", "/dev/shm/swarm-iox2").unwrap();
        assert_ne!(d.path(), base.join("swarm-r1"));
        let meta = std::fs::symlink_metadata(d.path()).unwrap();
        assert_eq!(meta.mode() & 0o777, 0o700);
        let f = d.write("config.toml", "agents = 3\n").unwrap();
        assert_eq!(std::fs::metadata(&f).unwrap().mode() & 0o777, 0o600);
        // Exclusive: an existing file or link is never written through.
        assert!(d.write("config.toml", "x").is_err());
        std::os::unix::fs::symlink(base.join("victim"), d.path().join("iceoryx2.toml")).unwrap();
        assert!(d.write("iceoryx2.toml", "x").is_err());
        assert!(!base.join("victim").exists());
        std::fs::remove_file(d.path().join("iceoryx2.toml")).unwrap();
        d.mkdir("config").unwrap();
        d.write("config/iceoryx2.toml", "y").unwrap();
        let owner = read_owner(d.path()).unwrap();
        assert_eq!(owner.run_id, "r1");
        assert!(owner.launcher.is_alive());
        // A file someone else put there stays, and so does the directory.
        std::fs::write(d.path().join("notes"), "mine").unwrap();
        let path = d.path().to_path_buf();
        let left = d.remove();
        assert_eq!(left.len(), 1, "{left:?}");
        assert_eq!(std::fs::read_to_string(path.join("notes")).unwrap(), "mine");
        assert!(!path.join("config.toml").exists() && !path.join("config").exists());
        assert!(base.join("swarm-r1").join("theirs").is_file());
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn a_symlinked_name_is_never_followed() {
        let base = scratch("link");
        let target = base.join("target");
        std::fs::create_dir(&target).unwrap();
        std::os::unix::fs::symlink(&target, base.join("swarm-r2")).unwrap();
        let d = PrivateDir::create(&base, "r2", "/dev/shm/swarm-iox2").unwrap();
        assert!(!d.path().starts_with(&target));
        assert_eq!(std::fs::read_dir(&target).unwrap().count(), 0);
        assert!(d.remove().is_empty());
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn sweep_removes_a_gone_launchers_leftovers_only() {
        let base = scratch("sweep");
        // A live launcher's (this process's): kept.
        let live = PrivateDir::create(&base, "live", "/dev/shm/swarm-iox2").unwrap();
        // A gone launcher's: removed (its namespace has no files: nothing to clean).
        let gone = base.join("swarm-gone");
        std::fs::create_dir(&gone).unwrap();
        std::fs::set_permissions(&gone, std::fs::Permissions::from_mode(0o700)).unwrap();
        std::fs::write(
            gone.join(OWNER_FILE),
            format!(
                "{OWNER_HEADER}\nlauncher 4194304 1\nrun_id gone\nipc_base /dev/shm/swarm-iox2\n"
            ),
        )
        .unwrap();
        std::fs::write(gone.join("config.toml"), "").unwrap();
        // No owner record: not touched.
        let other = base.join("swarm-other");
        std::fs::create_dir(&other).unwrap();
        std::fs::set_permissions(&other, std::fs::Permissions::from_mode(0o700)).unwrap();
        let r = sweep(std::slice::from_ref(&base));
        assert_eq!(r.removed, vec![(gone.clone(), "gone".to_string())], "{r:?}");
        assert!(!gone.exists());
        assert!(live.path().join(OWNER_FILE).is_file());
        assert!(other.is_dir());
        live.remove();
        std::fs::remove_dir_all(&base).unwrap();
    }
}

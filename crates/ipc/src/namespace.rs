//! Run namespaces: every run gets its own iceoryx2 `global.prefix` and root
//! path so that parallel tests and concurrent runs never see each other.

use core::fmt;
use std::path::PathBuf;

/// Expired publisher connections a subscriber keeps (see [`RunNamespace`]'s
/// config; iceoryx2 0.10's default is 128).
pub const EXPIRED_CONNECTION_BUFFER: usize = 4;

use iceoryx2::config::Config;
use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::{CallbackProgression, FileName, Node, SemanticString};
use iceoryx2_bb_posix::process::ProcessId;

/// Longest accepted run id.
pub const MAX_RUN_ID_LEN: usize = 64;

/// Default directory under which every namespace's root path lives.
pub const ROOT_BASE: &str = "/tmp/swarm-iox2";

/// A base directory on tmpfs (see [`RunNamespace::with_base`]): iceoryx2
/// fsyncs its static files, which is free there and costly on a disk `/tmp`.
pub const FAST_ROOT_BASE: &str = "/dev/shm/swarm-iox2";

/// Longest accepted base directory of [`RunNamespace::with_base`].
pub const MAX_BASE_LEN: usize = 32;

/// A run id was rejected by [`RunNamespace::new`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NamespaceError {
    /// The run id is empty.
    Empty,
    /// The run id is longer than [`MAX_RUN_ID_LEN`] bytes.
    TooLong {
        /// The rejected run id.
        value: String,
        /// Its length in bytes.
        len: usize,
    },
    /// The run id contains a character outside `[A-Za-z0-9_-]`.
    InvalidCharacter {
        /// The rejected run id.
        value: String,
        /// The first offending character.
        ch: char,
    },
    /// The base directory of [`RunNamespace::with_base`] is not absolute, too
    /// long, or contains `..`.
    InvalidBase {
        /// The rejected base directory.
        value: String,
    },
    /// iceoryx2 rejected the derived prefix or root path (should not happen
    /// for a valid run id).
    Config {
        /// The rejected run id.
        value: String,
    },
}

impl fmt::Display for NamespaceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NamespaceError::Empty => write!(f, "invalid run id \"\": it must not be empty"),
            NamespaceError::TooLong { value, len } => write!(
                f,
                "invalid run id \"{value}\": {len} bytes long, at most {MAX_RUN_ID_LEN} allowed"
            ),
            NamespaceError::InvalidCharacter { value, ch } => write!(
                f,
                "invalid run id \"{value}\": character {ch:?} not allowed (only A-Z a-z 0-9 _ -)"
            ),
            NamespaceError::InvalidBase { value } => write!(
                f,
                "invalid namespace base directory \"{value}\": must be absolute, without '..', at most {MAX_BASE_LEN} bytes"
            ),
            NamespaceError::Config { value } => write!(
                f,
                "invalid run id \"{value}\": iceoryx2 rejected the derived prefix or root path"
            ),
        }
    }
}

impl std::error::Error for NamespaceError {}

/// Result of [`RunNamespace::cleanup`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanupReport {
    /// Nodes of the namespace found alive.
    pub alive: usize,
    /// Dead nodes found.
    pub dead: usize,
    /// Dead nodes whose stale resources were removed.
    pub cleaned: usize,
    /// Dead nodes that could not be cleaned (permissions, another cleaner, ...).
    pub failed: usize,
}

/// [`RunNamespace::remove_files`] refused or failed.
#[derive(Debug)]
pub enum RemoveError {
    /// Nodes of the namespace are still alive; nothing was removed.
    NodesAlive {
        /// How many.
        alive: usize,
    },
    /// The node list could not be read.
    List {
        /// iceoryx2's reason.
        cause: String,
    },
    /// A file or directory could not be removed.
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

impl fmt::Display for RemoveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RemoveError::NodesAlive { alive } => {
                write!(f, "{alive} node(s) of the namespace are still alive")
            }
            RemoveError::List { cause } => write!(f, "cannot list the namespace's nodes: {cause}"),
            RemoveError::Io { path, source } => {
                write!(f, "cannot remove {}: {source}", path.display())
            }
        }
    }
}

impl std::error::Error for RemoveError {}

/// The iceoryx2 namespace of one run, derived from a run id.
///
/// * `global.prefix` = `sw` + 16 hex digits of a 64-bit FNV-1a hash of the run
///   id + `.` (the `.` cannot occur in a run id, so one namespace's prefix is
///   never a prefix of another's: removing `/dev/shm/<prefix>*` is safe);
/// * root path = `/tmp/swarm-iox2/<16 hex>/`.
///
/// Both are hashed rather than spelled out because iceoryx2's event sockets
/// live in the root path and a Unix socket path has at most 107 bytes.
/// Every node of the run must be created with [`RunNamespace::config`]
/// (the ports of this crate do that).
#[derive(Debug, Clone)]
pub struct RunNamespace {
    run_id: String,
    base: String,
    hash: u64,
    config: Config,
}

fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl RunNamespace {
    /// Validates `run_id` (non-empty, at most [`MAX_RUN_ID_LEN`] bytes, only
    /// `[A-Za-z0-9_-]`) and derives the namespace.
    pub fn new(run_id: &str) -> Result<Self, NamespaceError> {
        Self::with_base(run_id, ROOT_BASE)
    }

    /// The namespace of a run's process (`--run-id`, `--ipc-base`): under
    /// `base`, or under [`FAST_ROOT_BASE`] without one.
    pub fn of_process(run_id: &str, base: Option<&str>) -> Result<Self, NamespaceError> {
        Self::with_base(run_id, base.unwrap_or(FAST_ROOT_BASE))
    }

    /// Like [`Self::new`] with the root path under `base` instead of
    /// [`ROOT_BASE`] (e.g. `/dev/shm/swarm-iox2`: a tmpfs makes iceoryx2's
    /// fsyncs free, see the crate doc). `base` must be an absolute path of
    /// at most [`MAX_BASE_LEN`] bytes without `..`, so that the event socket
    /// paths stay below the 107-byte limit. Every process of a run must use
    /// the same base.
    pub fn with_base(run_id: &str, base: &str) -> Result<Self, NamespaceError> {
        let base = base.trim_end_matches('/');
        if !base.starts_with('/') || base.len() > MAX_BASE_LEN || base.contains("..") {
            return Err(NamespaceError::InvalidBase {
                value: base.to_string(),
            });
        }
        if run_id.is_empty() {
            return Err(NamespaceError::Empty);
        }
        if let Some(ch) = run_id
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
        {
            return Err(NamespaceError::InvalidCharacter {
                value: run_id.to_string(),
                ch,
            });
        }
        if run_id.len() > MAX_RUN_ID_LEN {
            return Err(NamespaceError::TooLong {
                value: run_id.to_string(),
                len: run_id.len(),
            });
        }
        // Salted so that a future incompatible layout can change every path.
        let hash = fnv1a64(format!("swarm-ipc/v1/{run_id}").as_bytes());
        let mut config = Config::default();
        let bad = || NamespaceError::Config {
            value: run_id.to_string(),
        };
        config.global.prefix =
            FileName::new(format!("sw{hash:016x}.").as_bytes()).map_err(|_| bad())?;
        let root = iceoryx2::prelude::Path::new(format!("{base}/{hash:016x}/").as_bytes())
            .map_err(|_| bad())?;
        config.global.set_root_path(&root);
        // Dead-node cleanup is done explicitly (coordinator start, agent
        // restart, `cleanup()`), not by every node creation/destruction: with
        // 150 agents starting at once that is O(n^2) node-list scans, and a
        // node caught half-created may be judged dead (its details then
        // unreadable, iceoryx2 falls back to the global default config).
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        // The same for every service open: by default iceoryx2 0.10 reads the
        // details file of every node attached to the service (O(n) file reads
        // and TOML parses) on each open, which made one new plan subscription
        // cost ~2 ms at n = 30 and grow with n.
        config.global.service.cleanup_dead_nodes_on_open = false;
        // A subscriber sizes its slot map of connections for one publisher
        // plus this many expired ones (a publisher gone with samples still
        // unread), 128 by default: building those slots was ~3% of the
        // machine in a packed n = 150 swarm (`perf`, agents re-subscribing).
        // Our services have one publisher each; iceoryx2 keeps at least the
        // subscriber's max borrowed samples (2 or 4 here) anyway.
        config
            .defaults
            .publish_subscribe
            .subscriber_expired_connection_buffer = EXPIRED_CONNECTION_BUFFER;
        Ok(RunNamespace {
            run_id: run_id.to_string(),
            base: base.to_string(),
            hash,
            config,
        })
    }

    /// Turns iceoryx2's dead-node scan on every service open back on (its
    /// default; off in every run namespace, see [`RunNamespace::with_base`]).
    /// For measuring what the scan costs (`cargo run --release -p swarm-ipc
    /// --example connect_cost -- --scan-on-open`).
    pub fn with_scan_on_open(mut self, on: bool) -> Self {
        self.config.global.service.cleanup_dead_nodes_on_open = on;
        self
    }

    /// A namespace unique to this process and call site, for tests and tools:
    /// `<tag>-<pid>-<counter>-<nanos>` (the tag is sanitised and shortened).
    pub fn unique(tag: &str) -> Self {
        use std::sync::atomic::{AtomicU64, Ordering};
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let tag: String = tag
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '-'
                }
            })
            .take(32)
            .collect();
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let id = format!(
            "{}-{}-{}-{}",
            if tag.is_empty() { "ns" } else { &tag },
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed),
            nanos
        );
        RunNamespace::new(&id).expect("generated run id is valid")
    }

    /// The run id this namespace was derived from.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The iceoryx2 configuration every node of the run must use.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The iceoryx2 `global.prefix` (e.g. `sw0123456789abcdef.`).
    pub fn prefix(&self) -> String {
        format!("sw{:016x}.", self.hash)
    }

    /// The iceoryx2 root path (e.g. `/tmp/swarm-iox2/0123456789abcdef/`).
    pub fn root_path(&self) -> PathBuf {
        PathBuf::from(format!("{}/{:016x}/", self.base, self.hash))
    }

    /// A minimal iceoryx2 TOML config selecting this namespace, for the
    /// `iox2` CLI (`iox2 --config FILE service list`) or the Python bindings.
    pub fn iox2_config_toml(&self) -> String {
        format!(
            "[global]\nroot-path = \"{}\"\nprefix = \"{}\"\n",
            self.root_path().display(),
            self.prefix()
        )
    }

    /// Removes the stale resources of every dead node of this namespace
    /// (processes that were SIGKILLed or called `process::exit`). Alive
    /// nodes are left alone. Never fails: what cannot be read is counted in
    /// [`CleanupReport::failed`].
    pub fn cleanup(&self) -> CleanupReport {
        let mut report = CleanupReport::default();
        let mut dead = Vec::new();
        let listed = Node::<crate::common::Svc>::list(&self.config, |state| {
            match state {
                NodeState::Alive(_) => report.alive += 1,
                NodeState::Dead(view) => dead.push(view),
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => report.failed += 1,
            }
            CallbackProgression::Continue
        });
        if listed.is_err() {
            report.failed += 1;
        }
        report.dead = dead.len();
        for view in dead {
            match view.try_remove_stale_resources() {
                Ok(()) => report.cleaned += 1,
                Err(iceoryx2::node::NodeCleanupFailure::ResourcesAlreadyCleanedUp) => {
                    report.cleaned += 1
                }
                Err(_) => report.failed += 1,
            }
        }
        report
    }

    /// Process ids of the alive nodes of this namespace (diagnostics, and a
    /// way for a supervisor to find stragglers of a run).
    pub fn alive_node_pids(&self) -> Vec<u32> {
        let mut pids = Vec::new();
        let _ = Node::<crate::common::Svc>::list(&self.config, |state| {
            if let NodeState::Alive(view) = state {
                if let Some(d) = view.details() {
                    let pid: ProcessId = d.process_id();
                    pids.push(pid.value() as u32);
                }
            }
            CallbackProgression::Continue
        });
        pids
    }

    /// Indices of the agents whose node in this namespace is dead (their
    /// process was killed or exited without cleaning up): how a coordinator
    /// notices a dead agent at once instead of waiting for a timeout.
    pub fn dead_agents(&self) -> Vec<usize> {
        let mut out = Vec::new();
        let _ = Node::<crate::common::Svc>::list(&self.config, |state| {
            if let NodeState::Dead(view) = state {
                if let Some(d) = view.details() {
                    if let Some(i) = d
                        .name()
                        .as_str()
                        .strip_prefix("swarm-agent-")
                        .and_then(|s| s.parse::<usize>().ok())
                    {
                        out.push(i);
                    }
                }
            }
            CallbackProgression::Continue
        });
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Indices `< n` of the agents that have no alive node in this
    /// namespace: their process died (a dead node: SIGKILL, a crash) or
    /// exited (no node at all: a SIGTERM or an error made it drop its node
    /// cleanly). How a coordinator tells a dead agent whatever killed it;
    /// only meaningful for agents that have attached. `None` when nothing
    /// can be concluded now: the node list cannot be read, or some node's
    /// state or name cannot be (a node being created, one of another user),
    /// which might be an agent's; a later call decides.
    pub fn agents_without_live_node(&self, n: usize) -> Option<Vec<usize>> {
        let mut alive = vec![false; n];
        let mut unknown = false;
        let listed = Node::<crate::common::Svc>::list(&self.config, |state| {
            match state {
                NodeState::Alive(view) => match view.details() {
                    Some(d) => {
                        if let Some(i) = d
                            .name()
                            .as_str()
                            .strip_prefix("swarm-agent-")
                            .and_then(|s| s.parse::<usize>().ok())
                        {
                            if i < n {
                                alive[i] = true;
                            }
                        }
                    }
                    None => unknown = true,
                },
                NodeState::Dead(_) => {}
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => unknown = true,
            }
            CallbackProgression::Continue
        });
        listed.ok()?;
        if unknown {
            return None;
        }
        Some((0..n).filter(|&i| !alive[i]).collect())
    }

    /// After a run: cleans dead nodes, then removes the namespace's root
    /// directory and its `/dev/shm/<prefix>*` segments. Refuses (removing
    /// nothing) while any node of the namespace is alive — drop every port
    /// set of the run first. Idempotent.
    pub fn remove_files(&self) -> Result<(), RemoveError> {
        let report = self.cleanup();
        if report.alive > 0 {
            return Err(RemoveError::NodesAlive {
                alive: report.alive,
            });
        }
        let root = self.root_path();
        match std::fs::remove_dir_all(&root) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(RemoveError::Io { path: root, source }),
        }
        let prefix = self.prefix();
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for entry in entries.flatten() {
                let name = entry.file_name();
                if name.to_string_lossy().starts_with(&prefix) {
                    let path = entry.path();
                    match std::fs::remove_file(&path) {
                        Ok(()) => {}
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                        Err(source) => return Err(RemoveError::Io { path, source }),
                    }
                }
            }
        }
        Ok(())
    }

    /// Files this namespace currently owns (root directory tree and
    /// `/dev/shm` segments); for tests and diagnostics.
    pub fn leftover_files(&self) -> Vec<PathBuf> {
        fn walk(dir: &std::path::Path, out: &mut Vec<PathBuf>) {
            if let Ok(entries) = std::fs::read_dir(dir) {
                for e in entries.flatten() {
                    let p = e.path();
                    if p.is_dir() {
                        walk(&p, out);
                    } else {
                        out.push(p);
                    }
                }
            }
        }
        let mut out = Vec::new();
        walk(&self.root_path(), &mut out);
        let prefix = self.prefix();
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    out.push(e.path());
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_run_ids_naming_the_value() {
        assert_eq!(RunNamespace::new("").unwrap_err(), NamespaceError::Empty);
        for bad in ["a b", "run/1", "x.y", "ümlaut", "semi;colon", "../up"] {
            let err = RunNamespace::new(bad).unwrap_err();
            assert!(
                matches!(err, NamespaceError::InvalidCharacter { .. }),
                "{bad}: {err:?}"
            );
            assert!(err.to_string().contains(bad), "{err}");
        }
        let long = "a".repeat(MAX_RUN_ID_LEN + 1);
        let err = RunNamespace::new(&long).unwrap_err();
        assert!(matches!(err, NamespaceError::TooLong { len, .. } if len == MAX_RUN_ID_LEN + 1));
        assert!(err.to_string().contains(&long));
    }

    #[test]
    fn accepts_good_run_ids_and_derives_distinct_paths() {
        let a = RunNamespace::new("a").unwrap();
        let ab = RunNamespace::new("a_b").unwrap();
        let max = RunNamespace::new(&"Z9-_".repeat(16)).unwrap();
        assert_eq!(max.run_id().len(), MAX_RUN_ID_LEN);
        assert_ne!(a.prefix(), ab.prefix());
        assert_ne!(a.root_path(), ab.root_path());
        assert!(!ab.prefix().starts_with(&a.prefix()));
        assert!(a.root_path().starts_with(ROOT_BASE));
        assert_eq!(
            a.config().global.prefix.as_bytes(),
            a.prefix().as_bytes(),
            "config carries the prefix"
        );
        assert_eq!(
            a.config().global.root_path().as_bytes(),
            a.root_path().to_str().unwrap().as_bytes()
        );
        // deterministic: every process of a run derives the same namespace
        assert_eq!(RunNamespace::new("a").unwrap().prefix(), a.prefix());
        // socket path budget: root + prefix + 39-digit id + ".event" < 108
        assert!(a.root_path().to_str().unwrap().len() + a.prefix().len() + 39 + 6 < 108);
        assert!(a.iox2_config_toml().contains(&a.prefix()));
    }

    #[test]
    fn base_directory_is_validated() {
        let fast = RunNamespace::with_base("r1", FAST_ROOT_BASE).unwrap();
        assert!(fast.root_path().starts_with(FAST_ROOT_BASE));
        assert_eq!(fast.prefix(), RunNamespace::new("r1").unwrap().prefix());
        for bad in [
            "relative/dir",
            "/a/../b",
            &format!("/{}", "x".repeat(MAX_BASE_LEN)),
        ] {
            let err = RunNamespace::with_base("r1", bad).unwrap_err();
            assert!(matches!(err, NamespaceError::InvalidBase { .. }), "{bad}");
            assert!(err.to_string().contains(bad.trim_end_matches('/')));
        }
    }

    #[test]
    fn unique_namespaces_differ() {
        let x = RunNamespace::unique("t e/st");
        let y = RunNamespace::unique("t e/st");
        assert_ne!(x.run_id(), y.run_id());
        assert_ne!(x.prefix(), y.prefix());
    }
}

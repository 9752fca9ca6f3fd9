//! `swarm run`: the multi-process swarm — one coordinator and n agent
//! processes over iceoryx2 (the default) or Zenoh (`--transport zenoh`),
//! supervised.
//!
//! The launcher writes the resolved configuration, starts the coordinator and
//! waits for its `READY` line (every service then exists, sized for n; over
//! Zenoh, its session listens), then starts the agents (all but
//! `--manual-agent I`, whose command it prints).
//!
//! Over Zenoh on this host the coordinator listens on `--zenoh-listen`
//! (default: `tcp/127.0.0.1:PORT`, a port free when the run starts), the
//! agents connect to `--zenoh-connect` (default: the coordinator's
//! endpoint) in `--zenoh-mode` (default: client), and every process gets
//! the run's key file (`--zenoh-key-file`, default: a fresh random key in
//! the run's private directory, readable by this user only).
//! It supervises them: an agent that dies is reported by id and cause (the
//! coordinator declares it failed and the run goes on); a coordinator
//! failure, Ctrl-C or SIGTERM stops every process it started (SIGTERM, then
//! SIGKILL after 1 s) and removes the run's shared memory and partial output
//! (also `DIR.partial` of a coordinator that was killed or aborted).
//!
//! Everything is checked before anything starts: the configuration, every
//! flag, the output directory, the run id (refused while a live run uses
//! it) and the file-descriptor budget of n agents. The run's private
//! directory ([`crate::scratch`]) is created exclusively and at the end
//! loses exactly what the run put there.

use crate::common::{check_agent_index, default_out, CliError, DumpFlags, FinishFlags, RunFlags};
use clap::Args;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use swarm_config::Strategy;
use swarm_ipc::RunNamespace;

/// Flags of `swarm run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub run: RunFlags,
    /// How the coordinator paces steps: as fast as the plans come, or one
    /// step per period T of wall time.
    #[arg(long, value_parser = crate::common::clock_names())]
    pub clock: Option<String>,
    /// Run directory to write (default runs/run-STRATEGY-nN-seedS).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start every process but agent I, print the command that starts it, and wait for it.
    #[arg(long)]
    pub manual_agent: Option<usize>,
    /// Write one log file per process into this directory.
    #[arg(long)]
    pub log_dir: Option<PathBuf>,
    /// Log level of the agents and the coordinator.
    #[arg(long, default_value = "warn")]
    pub process_log_level: String,
    /// Run id (names the iceoryx2 namespace; default: derived from the PID and time).
    #[arg(long)]
    pub run_id: Option<String>,
    #[command(flatten)]
    pub dump: DumpFlags,
    /// Lockstep: seconds without a plan before an agent is declared failed
    /// (0.1 to 86400).
    #[arg(long, default_value_t = 5.0, value_parser = swarm_coordinator::parse_timeout_s)]
    pub agent_timeout_s: f64,
    /// Linux scheduling policy of the agents: batch (SCHED_BATCH, no
    /// wake-up preemption: faster; the default) | normal (SCHED_OTHER) |
    /// fifo (SCHED_FIFO, each agent's priority set every step by its place
    /// in the dependency graph: fastest; needs root, CAP_SYS_NICE or
    /// `ulimit -r 49`).
    #[arg(long, value_enum, default_value_t = swarm_agent::Scheduling::Batch)]
    pub agent_scheduling: swarm_agent::Scheduling,
    /// Respawn an agent process that dies; it rejoins from the current true state.
    #[arg(long)]
    pub restart_failed: bool,
    #[command(flatten)]
    pub finish: FinishFlags,
    /// Print the resolved configuration (TOML, readable by `--config`) and
    /// exit without starting anything.
    #[arg(long)]
    pub print_config: bool,
    /// The transport. For Zenoh: `--zenoh-listen` is the coordinator's
    /// endpoint, `--zenoh-connect` what the agents connect to (default: the
    /// coordinator's), `--zenoh-mode` the agents' mode (default: client).
    #[command(flatten)]
    pub transport: swarm_ipc::TransportArgs,
}

/// The transport flags of the coordinator and of the agents of one run.
#[derive(Debug, Clone)]
struct ProcessTransports {
    coordinator: Vec<String>,
    agent: Vec<String>,
    /// What `swarm run` prints for observers.
    describe: String,
}

/// A TCP port on `host` that is free now (bound and released: the race
/// with another process taking it before the coordinator binds it is
/// possible but harmless, the coordinator then fails to listen and the run
/// fails cleanly).
pub(crate) fn free_port(host: &str) -> Result<u16, CliError> {
    std::net::TcpListener::bind((host, 0))
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| CliError::Failed(format!("cannot find a free TCP port on {host}: {e}")))
}

/// `tcp/0.0.0.0:P` (any address) is reached from this host as `tcp/127.0.0.1:P`.
fn reachable_here(endpoint: &str) -> String {
    for any in ["tcp/0.0.0.0:", "tcp/[::]:"] {
        if let Some(port) = endpoint.strip_prefix(any) {
            return format!("tcp/127.0.0.1:{port}");
        }
    }
    endpoint.to_string()
}

/// A key file holds 32 hex digits (see `swarm_zenoh::key`).
fn check_key_file(path: &Path) -> Result<(), CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::Invalid(format!("invalid --zenoh-key-file {}: {e}", path.display()))
    })?;
    let t = text.trim();
    if t.len() != 32 || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(CliError::Invalid(format!(
            "invalid --zenoh-key-file {}: expected 32 hex digits (a 128-bit key)",
            path.display()
        )));
    }
    Ok(())
}

/// Writes a fresh random run key (32 hex digits, 128 bits) into the run's
/// private directory, readable by this user only.
fn write_run_key(private: &mut crate::scratch::PrivateDir) -> Result<PathBuf, CliError> {
    use std::io::Read;
    let mut key = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut key))
        .map_err(|e| CliError::Failed(format!("cannot read /dev/urandom: {e}")))?;
    let hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    private
        .write(crate::scratch::ZENOH_KEY_FILE, &format!("{hex}\n"))
        .map_err(|e| {
            CliError::Failed(format!(
                "cannot write {}: {e}",
                private
                    .path()
                    .join(crate::scratch::ZENOH_KEY_FILE)
                    .display()
            ))
        })
}

fn process_transports(
    t: &swarm_ipc::TransportArgs,
    run_id: &str,
    private: &mut crate::scratch::PrivateDir,
) -> Result<ProcessTransports, CliError> {
    use swarm_ipc::{TransportKind, ZenohMode};
    if t.transport == TransportKind::Iceoryx2 {
        let a = t.to_args();
        return Ok(ProcessTransports {
            coordinator: a.clone(),
            agent: a,
            describe: String::new(),
        });
    }
    let listen = if t.zenoh_listen.is_empty() {
        vec![format!("tcp/127.0.0.1:{}", free_port("127.0.0.1")?)]
    } else {
        t.zenoh_listen.clone()
    };
    let connect = if t.zenoh_connect.is_empty() {
        listen.iter().map(|e| reachable_here(e)).collect()
    } else {
        t.zenoh_connect.clone()
    };
    let key = match &t.zenoh_key_file {
        Some(k) => k.clone(),
        None => write_run_key(private)?,
    };
    let mode = t.zenoh_mode.unwrap_or(ZenohMode::Client);
    let coordinator = swarm_ipc::TransportArgs {
        transport: TransportKind::Zenoh,
        zenoh_listen: listen.clone(),
        zenoh_connect: Vec::new(),
        zenoh_mode: Some(ZenohMode::Peer),
        zenoh_key_file: Some(key.clone()),
    };
    let agent = swarm_ipc::TransportArgs {
        transport: TransportKind::Zenoh,
        // A peer agent listens too (the others connect to it); on loopback,
        // on a port the kernel picks.
        zenoh_listen: match mode {
            ZenohMode::Peer => vec!["tcp/127.0.0.1:0".into()],
            ZenohMode::Client => Vec::new(),
        },
        zenoh_connect: connect,
        zenoh_mode: Some(mode),
        zenoh_key_file: Some(key.clone()),
    };
    Ok(ProcessTransports {
        coordinator: coordinator.to_args(),
        agent: agent.to_args(),
        describe: format!(
            "run {run_id}: Zenoh, coordinator on {}, agents in {mode} mode; key expressions swarm/{run_id}/..., key file {}",
            listen.join(" "),
            key.display()
        ),
    })
}

fn bin_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("SWARM_BIN_DIR") {
        return PathBuf::from(d);
    }
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: sending a signal to a PID we started and have not yet reaped.
    unsafe {
        libc::kill(child.id() as libc::pid_t, sig);
    }
}

/// Stop every started process: SIGTERM, then SIGKILL after `grace`.
fn stop_all(children: &mut [(String, Child)], grace: Duration) {
    for (_, c) in children.iter_mut() {
        if matches!(c.try_wait(), Ok(None)) {
            signal(c, libc::SIGTERM);
        }
    }
    let until = Instant::now() + grace;
    while Instant::now() < until
        && children
            .iter_mut()
            .any(|(_, c)| matches!(c.try_wait(), Ok(None)))
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    for (_, c) in children.iter_mut() {
        if matches!(c.try_wait(), Ok(None)) {
            let _ = c.kill();
        }
        let _ = c.wait();
    }
}

/// Children die with the launcher: if it is SIGKILLed, the kernel sends them
/// SIGTERM, so no orphan outlives a run.
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: prctl is async-signal-safe and touches only the child's own state.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
}

fn log_sink(log_dir: &Option<PathBuf>, name: &str) -> Result<Stdio, CliError> {
    match log_dir {
        Some(d) => {
            let f = std::fs::File::create(d.join(format!("{name}.log"))).map_err(|e| {
                CliError::Failed(format!("cannot create log file in {}: {e}", d.display()))
            })?;
            Ok(Stdio::from(f))
        }
        None => Ok(Stdio::inherit()),
    }
}

fn describe(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown status".into(),
    }
}

/// Run `swarm run`.
pub fn run(args: &RunArgs) -> Result<(), CliError> {
    swarm_ipc::quiet_iceoryx2_log();
    if let (Some(c), true) = (&args.clock, args.run.sets("clock")) {
        return Err(CliError::Invalid(format!(
            "invalid --set clock=...: `clock` is also given by --clock {}; give it once",
            swarm_config::shorten(c)
        )));
    }
    let mut cfg = args.run.resolve()?;
    if let Some(c) = &args.clock {
        cfg.clock = c.parse()?;
    }
    if args.print_config {
        crate::common::print_config(&cfg);
        return Ok(());
    }
    if cfg.strategy == Strategy::Csmpc {
        return Err(CliError::Invalid(
            "invalid --strategy csmpc for swarm run: the centralised baseline runs in `swarm sim`"
                .into(),
        ));
    }
    if let Err(e) = tracing_subscriber::EnvFilter::try_new(&args.process_log_level) {
        return Err(CliError::Invalid(format!(
            "invalid --process-log-level {:?}: {e} (use error, warn, info, debug or trace)",
            swarm_config::shorten(&args.process_log_level)
        )));
    }
    let out = args.out.clone().unwrap_or_else(|| default_out("run", &cfg));
    swarm_output::check_target(&out).map_err(|e| CliError::Invalid(e.to_string()))?;
    for (flag, v) in [
        ("--manual-agent", args.manual_agent),
        ("--dump-agent", args.dump.dump_agent),
    ] {
        if let Some(i) = v {
            check_agent_index(flag, i, &cfg)?;
        }
    }
    check_scheduling(args.agent_scheduling)?;
    args.transport.check().map_err(CliError::Invalid)?;
    let zenoh = args.transport.transport == swarm_ipc::TransportKind::Zenoh;
    if zenoh && !cfg!(feature = "zenoh") {
        return Err(CliError::Invalid(
            "invalid --transport zenoh: this build has no Zenoh transport (built without the `zenoh` feature)"
                .into(),
        ));
    }
    if let Some(k) = &args.transport.zenoh_key_file {
        check_key_file(k)?;
    }
    #[cfg(feature = "zenoh")]
    if zenoh {
        swarm_zenoh::runtime::check_env().map_err(|e| CliError::Invalid(e.to_string()))?;
    }
    args.dump.check_step(&cfg)?;
    if !zenoh {
        // The children inherit the raised limit; n agents must fit in it.
        let _ = swarm_ipc::raise_fd_limit();
        swarm_ipc::check_fd_budget(cfg.agents).map_err(CliError::Invalid)?;
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let run_id = args
        .run_id
        .clone()
        .unwrap_or_else(|| format!("run-{}-{nanos}", std::process::id()));
    let base = swarm_ipc::namespace::FAST_ROOT_BASE;
    let ns =
        RunNamespace::with_base(&run_id, base).map_err(|e| CliError::Invalid(e.to_string()))?;
    if !zenoh {
        let live = ns.alive_node_pids();
        if !live.is_empty() {
            return Err(CliError::Invalid(format!(
                "invalid --run-id {run_id}: a live run uses it (processes {live:?}); choose another run id"
            )));
        }
    }
    if let Some(d) = &args.log_dir {
        std::fs::create_dir_all(d)
            .map_err(|e| CliError::Invalid(format!("invalid --log-dir {}: {e}", d.display())))?;
    }
    // Leftovers of runs whose launcher was killed (see `swarm clean`).
    let swept = crate::scratch::sweep(&crate::scratch::sweep_bases());
    if !args.finish.quiet {
        for (dir, id) in &swept.removed {
            eprintln!(
                "removed the leftovers of run {id} (its launcher is gone): {} and its shared memory",
                dir.display()
            );
        }
    }
    let mut private = crate::scratch::PrivateDir::create(&crate::scratch::base(), &run_id, base)
        .map_err(CliError::Failed)?;
    let prepared = prepare_private(args, &cfg, &run_id, &ns, zenoh, &mut private);
    let prepared = match prepared {
        Ok(p) => p,
        Err(e) => {
            private.remove();
            return Err(e);
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let mut coord_pid = None;
    let result = supervise(args, &cfg, &run_id, &prepared, &out, &stop, &mut coord_pid);
    // Whatever happened: no stale shared memory of this run survives.
    let removed = if zenoh {
        Ok(())
    } else {
        ns.cleanup();
        ns.remove_files()
    };
    // A coordinator that was killed or aborted could not remove its partial output.
    if let (Err(_), Some(pid)) = (&result, coord_pid) {
        swarm_output::remove_partial_of(&out, pid);
    }
    match removed {
        Ok(()) => {
            for left in private.remove() {
                eprintln!("warning: left in place (not written by this run): {left}");
            }
        }
        Err(e) => {
            // Keep the owner record: once the last process lets go, the
            // next run or `swarm clean` removes the rest.
            eprintln!(
                "warning: the run's shared memory stays for now ({e}: an observer still attached?); \
                 `swarm clean` or the next `swarm run` removes it and {} once they are gone",
                private.path().display()
            );
        }
    }
    let summary = result?;
    args.finish.finish(&summary, &out);
    Ok(())
}

/// What the processes of a run are given: the configuration file in the
/// run's private directory and their transport flags.
struct Prepared {
    cfg_path: PathBuf,
    transports: ProcessTransports,
}

/// Writes the run's files into its private directory: the configuration
/// the processes read, and either the iceoryx2 configuration for observers
/// or (Zenoh) the run key.
fn prepare_private(
    args: &RunArgs,
    cfg: &swarm_config::Config,
    run_id: &str,
    ns: &RunNamespace,
    zenoh: bool,
    private: &mut crate::scratch::PrivateDir,
) -> Result<Prepared, CliError> {
    let fail = |dir: &Path, e: std::io::Error| {
        CliError::Failed(format!("cannot write into {}: {e}", dir.display()))
    };
    let cfg_path = private
        .write("config.toml", &cfg.to_toml_string())
        .map_err(|e| fail(private.path(), e))?;
    let transports = process_transports(&args.transport, run_id, private)?;
    if zenoh {
        if !args.finish.quiet {
            eprintln!("{}", transports.describe);
        }
    } else {
        let observer_cfg = private
            .write("iceoryx2.toml", &ns.iox2_config_toml())
            .map_err(|e| fail(private.path(), e))?;
        // Also as config/iceoryx2.toml: the iox2 CLI reads that path relative to its working directory.
        private
            .mkdir("config")
            .and_then(|_| private.write("config/iceoryx2.toml", &ns.iox2_config_toml()))
            .map_err(|e| fail(private.path(), e))?;
        if !args.finish.quiet {
            eprintln!(
                "run {run_id}: iceoryx2 config for observers (iox2, Python bindings): {}",
                observer_cfg.display()
            );
        }
    }
    Ok(Prepared {
        cfg_path,
        transports,
    })
}

/// `--agent-scheduling fifo` needs permission: asked before anything
/// starts (on a thread of its own), refused as invalid input.
pub(crate) fn check_scheduling(s: swarm_agent::Scheduling) -> Result<(), CliError> {
    if s != swarm_agent::Scheduling::Fifo {
        return Ok(());
    }
    swarm_sched::fifo_permitted().map_err(|e| {
        CliError::Invalid(format!(
            "invalid --agent-scheduling fifo: this user may not use SCHED_FIFO priority {} ({e}); \
             run as root, with CAP_SYS_NICE, or after `ulimit -r {}`, or use batch",
            swarm_sched::COORDINATOR_PRIORITY,
            swarm_sched::COORDINATOR_PRIORITY
        ))
    })
}

fn supervise(
    args: &RunArgs,
    cfg: &swarm_config::Config,
    run_id: &str,
    prepared: &Prepared,
    out: &Path,
    stop: &AtomicBool,
    coord_pid_out: &mut Option<u32>,
) -> Result<swarm_output::Summary, CliError> {
    let cfg_path = &prepared.cfg_path;
    let transports = &prepared.transports;
    let bins = bin_dir();
    let coord_bin = bins.join("swarm-coordinator");
    let agent_bin = bins.join("swarm-agent");
    let mut coord_cmd = Command::new(&coord_bin);
    die_with_parent(&mut coord_cmd);
    let mut coord = coord_cmd
        .arg("--run-id")
        .arg(run_id)
        .arg("--config")
        .arg(cfg_path)
        .arg("--out")
        .arg(out)
        .arg(format!("--agent-timeout-s={}", args.agent_timeout_s))
        .arg("--log-level")
        .arg(&args.process_log_level)
        .arg("--agent-scheduling")
        .arg(args.agent_scheduling.as_str())
        .args(&transports.coordinator)
        .arg("--hello-timeout-s")
        .arg(if args.manual_agent.is_some() {
            "3600"
        } else {
            "60"
        })
        .stdout(Stdio::piped())
        .stderr(log_sink(&args.log_dir, "coordinator")?)
        .spawn()
        .map_err(|e| CliError::Failed(format!("cannot start {}: {e}", coord_bin.display())))?;
    let coord_pid = coord.id();
    *coord_pid_out = Some(coord_pid);
    let stdout = coord.stdout.take();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        if let Some(s) = stdout {
            for line in BufReader::new(s).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        }
    });
    let mut children: Vec<(String, Child)> = vec![("coordinator".into(), coord)];
    let ready_by = Instant::now() + Duration::from_secs(60);
    loop {
        if let Ok(line) = rx.recv_timeout(Duration::from_millis(20)) {
            if line.starts_with("READY") {
                break;
            }
        }
        let exited = children[0].1.try_wait().ok().flatten();
        if let Some(st) = exited {
            return Err(CliError::Failed(format!(
                "the coordinator exited before it was ready ({})",
                describe(st)
            )));
        }
        if stop.load(Ordering::SeqCst) || Instant::now() > ready_by {
            stop_all(&mut children, Duration::from_secs(1));
            return Err(CliError::Failed(
                "interrupted before the coordinator was ready".into(),
            ));
        }
    }
    let dump_dir = swarm_output::partial_path(out);
    let agent_cmd = |i: usize| -> Command {
        let mut c = Command::new(&agent_bin);
        c.arg("--run-id")
            .arg(run_id)
            .arg("--agent")
            .arg(i.to_string())
            .arg("--config")
            .arg(cfg_path);
        c.arg("--coordinator-pid").arg(coord_pid.to_string());
        c.arg("--log-level").arg(&args.process_log_level);
        c.arg("--scheduling").arg(args.agent_scheduling.as_str());
        c.args(&transports.agent);
        if args.dump.dump_agent == Some(i) {
            if let Some(k) = args.dump.dump_step {
                c.arg("--dump-step")
                    .arg(k.to_string())
                    .arg("--dump-dir")
                    .arg(&dump_dir);
            }
        }
        c
    };
    let spawn_agent = |i: usize, attempt: u32| -> Result<Child, CliError> {
        let mut c = agent_cmd(i);
        die_with_parent(&mut c);
        let name = if attempt == 0 {
            format!("agent-{i}")
        } else {
            format!("agent-{i}-restart{attempt}")
        };
        c.stdout(Stdio::null())
            .stderr(log_sink(&args.log_dir, &name)?)
            .spawn()
            .map_err(|e| CliError::Failed(format!("cannot start {}: {e}", agent_bin.display())))
    };
    let mut agent_of: Vec<Option<usize>> = vec![None];
    for i in 0..cfg.agents {
        if args.manual_agent == Some(i) {
            continue;
        }
        match spawn_agent(i, 0) {
            Ok(c) => {
                children.push((format!("agent {i}"), c));
                agent_of.push(Some(i));
            }
            Err(e) => {
                stop_all(&mut children, Duration::from_secs(1));
                return Err(e);
            }
        }
    }
    let mut restarts = vec![0u32; cfg.agents];
    if let Some(i) = args.manual_agent {
        let c = agent_cmd(i);
        let mut line = c.get_program().to_string_lossy().into_owned();
        for a in c.get_args() {
            line.push(' ');
            line.push_str(&a.to_string_lossy());
        }
        println!("MANUAL AGENT {i}: start it with:\n{line}");
        use std::io::Write;
        let _ = std::io::stdout().flush();
    }
    let mut reported = vec![false; children.len()];
    loop {
        if stop.load(Ordering::SeqCst) {
            stop_all(&mut children, Duration::from_secs(1));
            return Err(CliError::Failed(
                "interrupted by signal: every process of the run was stopped".into(),
            ));
        }
        if let Some(st) = children[0].1.try_wait().ok().flatten() {
            if !st.success() {
                stop_all(&mut children, Duration::from_secs(1));
                return Err(CliError::Failed(format!(
                    "the coordinator failed ({}); every agent was stopped",
                    describe(st)
                )));
            }
            // Agents exit on the stop broadcast; give them a moment, then make sure.
            let until = Instant::now() + Duration::from_secs(3);
            while Instant::now() < until
                && children
                    .iter_mut()
                    .skip(1)
                    .any(|(_, c)| matches!(c.try_wait(), Ok(None)))
            {
                std::thread::sleep(Duration::from_millis(10));
            }
            stop_all(&mut children, Duration::from_millis(200));
            break;
        }
        let mut respawn = Vec::new();
        for (k, (name, c)) in children.iter_mut().enumerate().skip(1) {
            if reported[k] {
                continue;
            }
            if let Some(st) = c.try_wait().ok().flatten() {
                reported[k] = true;
                if !st.success() {
                    if args.restart_failed {
                        eprintln!("warning: {name} died ({}); restarting it", describe(st));
                        if let Some(i) = agent_of[k] {
                            respawn.push(i);
                        }
                    } else {
                        eprintln!("warning: {name} died ({}); the coordinator flies its UAV as a held obstacle", describe(st));
                    }
                }
            }
        }
        for i in respawn {
            restarts[i] += 1;
            match spawn_agent(i, restarts[i]) {
                Ok(c) => {
                    children.push((format!("agent {i} (restart {})", restarts[i]), c));
                    agent_of.push(Some(i));
                    reported.push(false);
                }
                Err(e) => eprintln!("warning: could not restart agent {i}: {e}"),
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    swarm_output::read_summary(&out.join("summary.json")).map_err(|e| {
        CliError::Failed(format!(
            "the run finished but its summary is unreadable: {e}"
        ))
    })
}

//! Flags shared by the subcommands, and turning them into a validated config.

use clap::Args;
use std::path::PathBuf;
use swarm_config::{Clock, Config, ConfigError, Policy, SolverKind, Strategy};

use swarm_config::{ExitKind, HasExitKind};

/// A command's failure: bad input (exit 2) or a runtime failure (exit 1).
#[derive(Debug)]
pub enum CliError {
    /// The user's input is wrong; nothing was written.
    Invalid(String),
    /// Something failed while running.
    Failed(String),
}

impl HasExitKind for CliError {
    fn exit_kind(&self) -> ExitKind {
        match self {
            CliError::Invalid(_) => ExitKind::Invalid,
            CliError::Failed(_) => ExitKind::Failed,
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Invalid(m) | CliError::Failed(m) => f.write_str(m),
        }
    }
}

impl From<ConfigError> for CliError {
    fn from(e: ConfigError) -> Self {
        CliError::Invalid(e.to_string())
    }
}

/// `invalid FLAG I` unless agent `i` is one of the swarm's.
pub fn check_agent_index(flag: &str, i: usize, cfg: &Config) -> Result<(), CliError> {
    if i >= cfg.agents {
        return Err(CliError::Invalid(format!(
            "invalid {flag} {i}: the swarm has agents 0..{}",
            cfg.agents - 1
        )));
    }
    Ok(())
}

/// The problem dump of `swarm sim` and `swarm run`: one agent's local
/// problem at one step.
#[derive(Args, Debug, Clone, Default)]
pub struct DumpFlags {
    /// Dump this agent's local problem (with --dump-step) into the run directory.
    #[arg(long, requires = "dump_step")]
    pub dump_agent: Option<usize>,
    /// Step at which to dump (with --dump-agent).
    #[arg(long, requires = "dump_agent")]
    pub dump_step: Option<u64>,
}

impl DumpFlags {
    /// `invalid --dump-step K` unless step `K` is one of the run's.
    pub fn check_step(&self, cfg: &Config) -> Result<(), CliError> {
        if let Some(k) = self.dump_step {
            if k >= cfg.steps() {
                return Err(CliError::Invalid(format!(
                    "invalid --dump-step {k}: the run has steps 0..{}",
                    cfg.steps() - 1
                )));
            }
        }
        Ok(())
    }

    /// The dump asked for, checked against `cfg` (agent first, then step).
    pub fn request(&self, cfg: &Config) -> Result<Option<swarm_sim::DumpRequest>, CliError> {
        match (self.dump_agent, self.dump_step) {
            (Some(agent), Some(step)) => {
                check_agent_index("--dump-agent", agent, cfg)?;
                self.check_step(cfg)?;
                Ok(Some(swarm_sim::DumpRequest { agent, step }))
            }
            _ => Ok(None),
        }
    }
}

/// What `swarm sim` and `swarm run` do with a finished run directory.
#[derive(Args, Debug, Clone, Default)]
pub struct FinishFlags {
    /// Do not draw the run's figures nor write its replay.html and trajectories.gif.
    #[arg(long)]
    pub no_plots: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

impl FinishFlags {
    /// Draws the figures of the run in `out` (unless `--no-plots`), then
    /// prints its summary (unless `--quiet`).
    pub fn finish(&self, summary: &swarm_output::Summary, out: &std::path::Path) {
        if !self.no_plots {
            crate::figures::plot_run_dir(out);
        }
        if !self.quiet {
            crate::report::print_summary(summary, out);
        }
    }
}

/// Parameters every run takes. Flags override `--config`, which overrides the defaults.
#[derive(Args, Debug, Clone, Default)]
pub struct RunFlags {
    /// Number of UAVs n.
    #[arg(long, short = 'n')]
    pub agents: Option<usize>,
    /// Seed of the initial condition.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Simulated time in seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Controller: the paper's distributed switching MPC, its centralised
    /// form, or the distributed CLF baseline.
    #[arg(long, value_parser = names(Strategy::ALL.iter().map(|v| v.as_str())))]
    pub strategy: Option<String>,
    /// Which mode sequences the local solvers choose from.
    #[arg(long, value_parser = names(Policy::ALL.iter().map(|v| v.as_str())))]
    pub policy: Option<String>,
    /// Local solver implementation (both give the same plans).
    #[arg(long, value_parser = names(SolverKind::ALL.iter().map(|v| v.as_str())))]
    pub solver: Option<String>,
    /// TOML file with any parameter of the configuration (see README).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Set any parameter by its TOML key, e.g. `--set far_field_weight=0.1` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// The allowed values of `--clock` (`swarm run`, `swarm bench`).
pub fn clock_names() -> clap::builder::PossibleValuesParser {
    names(Clock::ALL.iter().map(|v| v.as_str()))
}

/// Print the resolved configuration as TOML, the form `--config` reads
/// back (what `--print-config` shows instead of running).
pub fn print_config(cfg: &Config) {
    print!("{}", cfg.to_toml_string());
}

/// A flag's allowed values, listed by `--help` and checked by clap (the
/// names are the configuration's, so the two cannot drift).
fn names(values: impl Iterator<Item = &'static str>) -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(values)
}

impl RunFlags {
    /// Defaults, then the file, then the flags; validated once. Every
    /// `--set` is checked: an empty key, an unknown key, a bad value, or a
    /// key also given by its own flag (`--set agents=0 -n 5`) is refused.
    pub fn resolve(&self) -> Result<Config, CliError> {
        self.resolve_for(&[])
    }

    /// [`Self::resolve`] for a command that does not use some keys
    /// (`(key, why)`): a `--set` of one of them is accepted (a file or a
    /// script may set it for every command) with a warning that says so.
    pub fn resolve_for(&self, unused: &[(&str, &str)]) -> Result<Config, CliError> {
        let mut cfg = match &self.config {
            Some(p) => Config::from_toml_file(p)?,
            None => Config::default(),
        };
        for kv in &self.set {
            let quoted = swarm_config::shorten(kv);
            let (k, v) = kv.split_once('=').ok_or_else(|| {
                CliError::Invalid(format!("invalid --set {quoted:?}: expected KEY=VALUE"))
            })?;
            let k = k.trim();
            if k.is_empty() {
                return Err(CliError::Invalid(format!(
                    "invalid --set {quoted:?}: the key before '=' is empty (expected KEY=VALUE, e.g. --set dt=0.01)"
                )));
            }
            if let Some(flag) = self.flag_for(k) {
                return Err(CliError::Invalid(format!(
                    "invalid --set {quoted:?}: `{k}` is also given by {flag}; give it once"
                )));
            }
            cfg.set(k, v.trim())?;
            if let Some((_, why)) = unused.iter().find(|(key, _)| *key == k) {
                eprintln!("warning: --set {quoted}: {why}; ignored");
            }
        }
        if let Some(n) = self.agents {
            cfg.agents = n;
        }
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        if let Some(d) = self.duration {
            cfg.duration_s = d;
        }
        if let Some(s) = &self.strategy {
            cfg.strategy = s.parse()?;
        }
        if let Some(s) = &self.policy {
            cfg.policy = s.parse()?;
        }
        if let Some(s) = &self.solver {
            cfg.solver = s.parse()?;
        }
        swarm_sim::validate(&cfg)?;
        Ok(cfg)
    }

    /// The flag that also sets TOML key `key`, as given (`--agents 5`), if it was.
    fn flag_for(&self, key: &str) -> Option<String> {
        match key {
            "agents" => self.agents.map(|v| format!("--agents {v}")),
            "seed" => self.seed.map(|v| format!("--seed {v}")),
            "duration_s" => self.duration.map(|v| format!("--duration {v}")),
            "strategy" => self.strategy.as_ref().map(|v| format!("--strategy {v}")),
            "policy" => self.policy.as_ref().map(|v| format!("--policy {v}")),
            "solver" => self.solver.as_ref().map(|v| format!("--solver {v}")),
            _ => None,
        }
    }

    /// Whether `--set KEY=...` was given for `key`.
    pub fn sets(&self, key: &str) -> bool {
        self.set
            .iter()
            .any(|kv| kv.split_once('=').is_some_and(|(k, _)| k.trim() == key))
    }
}

/// The default run directory for a configuration.
pub fn default_out(kind: &str, cfg: &Config) -> PathBuf {
    PathBuf::from("runs").join(format!(
        "{kind}-{}-n{}-seed{}",
        cfg.strategy, cfg.agents, cfg.seed
    ))
}

/// Set up logging to stderr; `RUST_LOG` overrides `level`.
pub fn init_logging(level: &str) {
    swarm_ipc::init_logging(level, false);
}

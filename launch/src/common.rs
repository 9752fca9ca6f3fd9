//! Flags shared by the subcommands, and turning them into a validated config.

use clap::Args;
use std::path::PathBuf;
use swarm_config::{Config, ConfigError};

/// Exit status for invalid input (SPEC §6).
pub const EXIT_INVALID: u8 = 2;
/// Exit status for a runtime failure.
pub const EXIT_FAILURE: u8 = 1;

/// A command's failure: bad input (exit 2) or a runtime failure (exit 1).
#[derive(Debug)]
pub enum CliError {
    /// The user's input is wrong; nothing was written.
    Invalid(String),
    /// Something failed while running.
    Failed(String),
}

impl CliError {
    /// The process exit status.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Invalid(_) => EXIT_INVALID,
            CliError::Failed(_) => EXIT_FAILURE,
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
    /// dsmpc | csmpc | dclf
    #[arg(long)]
    pub strategy: Option<String>,
    /// full | single-switch | constant | nonholonomic
    #[arg(long)]
    pub policy: Option<String>,
    /// fast | exhaustive (both give the same plans)
    #[arg(long)]
    pub solver: Option<String>,
    /// TOML file with any parameter of the configuration (see README).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Set any parameter by its TOML key, e.g. `--set far_field_weight=0.1` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl RunFlags {
    /// Defaults, then the file, then the flags; validated once.
    pub fn resolve(&self) -> Result<Config, CliError> {
        let mut cfg = match &self.config {
            Some(p) => Config::from_toml_file(p)?,
            None => Config::default(),
        };
        for kv in &self.set {
            let (k, v) = kv.split_once('=').ok_or_else(|| {
                CliError::Invalid(format!("invalid --set {kv:?}: expected KEY=VALUE"))
            })?;
            cfg.set(k.trim(), v.trim())?;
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
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
}

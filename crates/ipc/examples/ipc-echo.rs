//! Agent stub for transport tests: answers every state broadcast with
//! `swarm_ipc::testing::echo_plan`, exits 0 on `command = stop`.
//!
//! Usage: `ipc-echo --run-id ID --agent I --agents N [--timeout-s S]`
//!
//! Exit status: 0 after stop (or SIGINT/SIGTERM), 2 on bad arguments,
//! 1 on a transport failure, 3 when no broadcast arrives within the timeout.

use std::process::ExitCode;
use std::time::Duration;

use swarm_ipc::{testing::echo_plan, AgentPorts, RunNamespace};

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|p| args.get(p + 1).cloned())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let parse = || -> Result<(RunNamespace, usize, usize, Duration), String> {
        let run = arg(&args, "--run-id").ok_or("missing --run-id")?;
        let ns = RunNamespace::new(&run).map_err(|e| e.to_string())?;
        let agent = arg(&args, "--agent")
            .ok_or("missing --agent")?
            .parse::<usize>()
            .map_err(|e| format!("invalid --agent: {e}"))?;
        let n = arg(&args, "--agents")
            .ok_or("missing --agents")?
            .parse::<usize>()
            .map_err(|e| format!("invalid --agents: {e}"))?;
        let t = arg(&args, "--timeout-s")
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|e| format!("invalid --timeout-s: {e}"))
            })
            .transpose()?
            .unwrap_or(10.0);
        Ok((ns, agent, n, Duration::from_secs_f64(t)))
    };
    let (ns, agent, n, timeout) = match parse() {
        Ok(v) => v,
        Err(e) => {
            eprintln!("ipc-echo: {e}");
            return ExitCode::from(2);
        }
    };
    let mut ports = match AgentPorts::open_timeout(&ns, agent, n, timeout) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("ipc-echo {agent}: {e}");
            return ExitCode::from(1);
        }
    };
    loop {
        let state = match ports.wait_state(timeout) {
            Ok(Some(s)) => s,
            Ok(None) => {
                eprintln!("ipc-echo {agent}: no state broadcast within {timeout:?}");
                return ExitCode::from(3);
            }
            Err(e) if e.is_termination() => return ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("ipc-echo {agent}: {e}");
                return ExitCode::from(1);
            }
        };
        if state.is_stop() {
            return ExitCode::SUCCESS;
        }
        let plan = echo_plan(&state, agent);
        drop(state);
        if let Err(e) = ports.publish_plan(&plan) {
            eprintln!("ipc-echo {agent}: {e}");
            return ExitCode::from(1);
        }
        if let Err(e) = ports.wake_coordinator() {
            eprintln!("ipc-echo {agent}: {e}");
            return ExitCode::from(1);
        }
    }
}

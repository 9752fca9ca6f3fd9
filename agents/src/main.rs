//! The `swarm-agent` binary (built by the swarm-launch package so that the
//! workspace tests find it next to `swarm`).
fn main() -> std::process::ExitCode {
    swarm_agent::main_entry()
}

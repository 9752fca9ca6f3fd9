//! The `swarm-coordinator` binary (built by the swarm-launch package).
fn main() -> std::process::ExitCode {
    swarm_coordinator::main_entry()
}

//! One plan handed to `K` readers: publish-subscribe (one publisher, `K`
//! subscribers, each receiving) against a blackboard (one writer, `K`
//! entry handles, each reading). Single process, a measurement of the
//! per-plan instruction cost only:
//!
//! `cargo run --release -p swarm-ipc --example plan_board_cost -- [K]`

use std::time::Instant;
use swarm_ipc::{namespace::FAST_ROOT_BASE, PlanMsg, RunNamespace, SwarmService};

use iceoryx2::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let k: usize = std::env::args()
        .nth(1)
        .map(|v| v.parse())
        .transpose()?
        .unwrap_or(30);
    let ns = RunNamespace::with_base(
        &format!("board-cost-{}", std::process::id()),
        FAST_ROOT_BASE,
    )?;
    let rounds = 20_000u32;
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let node = NodeBuilder::new()
            .config(ns.config())
            .create::<SwarmService>()?;
        let ps = node
            .service_builder(&"bench/ps".try_into()?)
            .publish_subscribe::<PlanMsg>()
            .max_subscribers(k + 1)
            .subscriber_max_buffer_size(1)
            .history_size(1)
            .enable_safe_overflow(true)
            .create()?;
        let publisher = ps.publisher_builder().max_loaned_samples(1).create()?;
        let subs: Vec<_> = (0..k)
            .map(|_| ps.subscriber_builder().buffer_size(1).create())
            .collect::<Result<_, _>>()?;
        let bb = node
            .service_builder(&"bench/bb".try_into()?)
            .blackboard_creator::<u64>()
            .max_readers(k + 1)
            .add::<PlanMsg>(0, PlanMsg::ZERO)
            .create()?;
        let writer = bb.writer_builder().create()?;
        let entry = writer.entry::<PlanMsg>(&0)?;
        let readers: Vec<_> = (0..k)
            .map(|_| bb.reader_builder().create())
            .collect::<Result<_, _>>()?;
        let handles: Vec<_> = readers
            .iter()
            .map(|r| r.entry::<PlanMsg>(&0))
            .collect::<Result<_, _>>()?;
        for round in 0..3 {
            let mut plan = PlanMsg::ZERO;
            let t = Instant::now();
            let mut seen = 0u64;
            for s in 0..rounds {
                plan.step = s as u64;
                publisher.loan_uninit()?.write_payload(plan).send()?;
                for sub in &subs {
                    if let Some(x) = sub.receive()? {
                        seen += x.payload().step;
                    }
                }
            }
            let ps_us = t.elapsed().as_secs_f64() * 1e6 / rounds as f64;
            let t = Instant::now();
            let mut seen_bb = 0u64;
            for s in 0..rounds {
                plan.step = s as u64;
                entry.update_with_copy(plan);
                for h in &handles {
                    seen_bb += h.get().step;
                }
            }
            let bb_us = t.elapsed().as_secs_f64() * 1e6 / rounds as f64;
            assert_eq!(
                seen, seen_bb,
                "both must deliver every plan to every reader"
            );
            println!(
                "round {round}: K = {k}: publish-subscribe {ps_us:.2} us, blackboard {bb_us:.2} us per plan and K reads ({:.1}x)",
                ps_us / bb_us
            );
        }
        Ok(())
    })();
    let _ = ns.remove_files();
    result
}

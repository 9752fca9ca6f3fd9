//! `solve` against `solve_brute_force` on many seeded tiny instances, the
//! infeasible fallback, and every input error.

use swarm_clf::{PairCost, SolveStatus};
use swarm_csmpc::scenarios::{paper_cost, paper_model, SplitMix};
use swarm_csmpc::{solve, solve_brute_force, CentralError, CentralPlan, CentralProblem, Choice};
use swarm_model::{Mode, ModelParams, State};

struct Instance {
    states: Vec<State>,
    prev: Vec<Mode>,
    horizon: usize,
    model: ModelParams,
    cost: PairCost,
    weights: Option<Vec<f64>>,
}

impl Instance {
    fn problem(&self) -> CentralProblem<'_> {
        CentralProblem {
            pair_weights: self.weights.as_deref(),
            states: &self.states,
            prev_modes: &self.prev,
            horizon: self.horizon,
            model: self.model,
            cost: self.cost,
        }
    }
}

/// A tiny random instance. Step lengths vary from the paper's 1 mm to
/// 10 cm so that changes matter; some pairs start just above `dlow` (the
/// distance constraint binds), some attitudes sit near their bounds (the
/// angle constraint binds), and previous modes are random.
fn instance(rng: &mut SplitMix, n: usize, horizon: usize) -> Instance {
    let mut model = paper_model();
    match rng.below(3) {
        0 => {}
        1 => {
            model.dt = 0.1;
            model.vbar = 0.3;
            model.wbar = 1.0;
        }
        _ => {
            model.dt = 0.1;
            model.vbar = 1.0;
            model.wbar = 2.0;
        }
    }
    let cost = paper_cost();
    let step_len = model.vbar * model.dt;
    let mut states: Vec<State> = Vec::with_capacity(n);
    for i in 0..n {
        let p = if i == 0 {
            [0.0, 0.0, 0.0]
        } else {
            let from = states[rng.below(i)];
            let r = if rng.unit() < 0.4 {
                cost.dlow + rng.range(0.0, 3.0 * step_len)
            } else {
                rng.range(cost.dlow + 0.01, cost.dbar + 0.8)
            };
            // Random direction.
            let z: f64 = rng.range(-1.0, 1.0);
            let a = rng.range(0.0, std::f64::consts::TAU);
            let s = (1.0 - z * z).sqrt();
            [
                from[0] + r * s * a.cos(),
                from[1] + r * s * a.sin(),
                from[2] + r * z,
            ]
        };
        let mut ang = [0.0; 3];
        let bounds = [model.phi_max, model.theta_max, model.psi_max];
        for k in 0..3 {
            ang[k] = match rng.below(4) {
                0 => 0.0,
                1 => rng.range(-bounds[k], bounds[k]),
                _ => {
                    let sgn = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
                    sgn * (bounds[k] - rng.range(0.0, 2.0 * model.wbar * model.dt))
                }
            };
        }
        states.push([p[0], p[1], p[2], ang[0], ang[1], ang[2]]);
    }
    let prev = (0..n)
        .map(|_| {
            if rng.unit() < 0.3 {
                Mode::HOLD
            } else {
                Mode::ALL[rng.below(13)]
            }
        })
        .collect();
    Instance {
        states,
        prev,
        horizon,
        model,
        cost,
        weights: None,
    }
}

/// Random symmetric pair weights: a third of the pairs keep 1, the others
/// get a weight in [0.01, 2) (the far pairs of `csmpc_far_field = local`
/// are below 1; above 1 tests the bounds' scaling the other way).
fn random_weights(rng: &mut SplitMix, n: usize) -> Vec<f64> {
    let mut w = vec![1.0; n * n];
    for i in 0..n {
        for j in (i + 1)..n {
            if rng.unit() < 2.0 / 3.0 {
                let v = rng.range(0.01, 2.0);
                w[i * n + j] = v;
                w[j * n + i] = v;
            }
        }
    }
    w
}

fn same(a: &CentralPlan, b: &CentralPlan) -> bool {
    a.modes == b.modes
        && a.predicted == b.predicted
        && a.cost.to_bits() == b.cost.to_bits()
        && a.status == b.status
}

#[derive(Default, Debug)]
struct Stats {
    total: usize,
    solved: usize,
    fallback: usize,
    not_all_keep: usize,
    rotation_first: usize,
}

fn check_many(seed: u64, n: usize, horizon: usize, count: usize) -> Stats {
    check_many_weighted(seed, n, horizon, count, false)
}

fn check_many_weighted(seed: u64, n: usize, horizon: usize, count: usize, weighted: bool) -> Stats {
    let mut rng = SplitMix::new(seed);
    let mut st = Stats::default();
    for k in 0..count {
        let mut inst = instance(&mut rng, n, horizon);
        if weighted {
            inst.weights = Some(random_weights(&mut rng, n));
        }
        let p = inst.problem();
        let fast = solve(&p).expect("valid");
        let slow = solve_brute_force(&p).expect("valid");
        assert!(
            same(&fast, &slow),
            "instance {k} (seed {seed}, n {n}, N {horizon}) differs:\n bnb   {:?} J {}\n brute {:?} J {}\n states {:?}\n prev {:?}",
            fast.schedule(&inst.prev),
            fast.cost,
            slow.schedule(&inst.prev),
            slow.cost,
            inst.states,
            inst.prev
        );
        // Predicted states are consistent with the modes (eq. 8 only).
        for i in 0..n {
            let mut x = inst.states[i];
            for t in 0..horizon {
                x = swarm_model::step(&x, fast.modes[i][t], &inst.model);
                assert_eq!(x, fast.predicted[i][t]);
            }
        }
        st.total += 1;
        match fast.status {
            SolveStatus::Solved => st.solved += 1,
            SolveStatus::InfeasibleFallback => st.fallback += 1,
        }
        let sched = fast.schedule(&inst.prev);
        if sched.iter().any(|c| *c != Choice::Keep) {
            st.not_all_keep += 1;
        }
        if let Choice::Switch { mode, .. } = sched[0] {
            if mode.keeps_position() && mode != Mode::HOLD {
                st.rotation_first += 1;
            }
        }
    }
    eprintln!("n {n} N {horizon}: {st:?}");
    st
}

#[test]
fn matches_brute_force_n3_h2() {
    let st = check_many(1, 3, 2, 400);
    assert!(st.solved > 200 && st.not_all_keep > 100, "{st:?}");
    assert!(st.fallback > 0, "{st:?}");
}

#[test]
fn matches_brute_force_n2_h3() {
    let st = check_many(2, 2, 3, 300);
    assert!(st.solved > 150 && st.not_all_keep > 50, "{st:?}");
}

#[test]
fn matches_brute_force_n4_h1() {
    let st = check_many(3, 4, 1, 400);
    assert!(st.solved > 200 && st.not_all_keep > 100, "{st:?}");
}

#[test]
fn matches_brute_force_larger() {
    check_many(4, 5, 2, 60);
    check_many(5, 3, 3, 15);
}

/// A hand-made tie: two agents far apart, both holding, horizon 1. Any
/// rotation leaves every position unchanged, so it costs exactly what
/// `Keep` costs; `Keep` comes first in the order.
/// Weighted pairs (`csmpc_far_field = local`): the branch and bound still
/// returns the brute force's plan, bit for bit.
#[test]
fn matches_brute_force_with_pair_weights() {
    let st = check_many_weighted(11, 3, 2, 300, true);
    assert!(st.solved > 150 && st.not_all_keep > 80, "{st:?}");
    let st = check_many_weighted(12, 4, 2, 60, true);
    assert!(st.solved > 30, "{st:?}");
}

/// Weights that are all exactly 1 change nothing: the same plan and the
/// same cost bits as eq. 9 without weights.
#[test]
fn unit_weights_equal_no_weights() {
    let mut rng = SplitMix::new(13);
    for _ in 0..100 {
        let mut inst = instance(&mut rng, 4, 2);
        let plain = solve(&inst.problem()).unwrap();
        inst.weights = Some(vec![1.0; 16]);
        assert!(same(&plain, &solve(&inst.problem()).unwrap()));
    }
}

/// Weights that are not n x n, not positive or not symmetric are refused.
#[test]
fn bad_pair_weights_are_refused() {
    let mut rng = SplitMix::new(14);
    let mut inst = instance(&mut rng, 3, 1);
    for w in [
        vec![1.0; 8],
        {
            let mut w = vec![1.0; 9];
            w[1] = 0.5;
            w
        },
        {
            let mut w = vec![1.0; 9];
            w[4] = 0.0;
            w
        },
        vec![f64::NAN; 9],
    ] {
        inst.weights = Some(w);
        assert!(matches!(
            solve(&inst.problem()),
            Err(CentralError::InvalidParameter(_))
        ));
    }
}

#[test]
fn ties_go_to_the_lexicographically_first_schedule() {
    let states = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.7875, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    let prev = [Mode::HOLD, Mode::HOLD];
    let p = CentralProblem {
        pair_weights: None,
        states: &states,
        prev_modes: &prev,
        horizon: 1,
        model: paper_model(),
        cost: paper_cost(),
    };
    let plan = solve(&p).unwrap();
    // At exactly dbar the cost is 0 and no move improves on it.
    assert_eq!(plan.schedule(&prev), vec![Choice::Keep]);
    assert_eq!(plan.cost, 0.0);
    assert!(same(&plan, &solve_brute_force(&p).unwrap()));
}

#[test]
fn infeasible_small_instance_falls_back_exactly() {
    // Two agents 0.3 m apart, well inside dlow = 0.45: no schedule is feasible.
    let states = [
        [0.0; 6],
        [0.3, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    let prev = [Mode::HOLD; 3];
    let p = CentralProblem {
        pair_weights: None,
        states: &states,
        prev_modes: &prev,
        horizon: 2,
        model: paper_model(),
        cost: paper_cost(),
    };
    let plan = solve(&p).unwrap();
    assert_eq!(plan.status, SolveStatus::InfeasibleFallback);
    assert_eq!(plan.cost, f64::INFINITY);
    assert!(same(&plan, &solve_brute_force(&p).unwrap()));
    // The fallback pushes the pair apart: agent 0 backs off along -x (mode 8).
    assert_eq!(
        plan.schedule(&prev)[0],
        Choice::Switch {
            agent: 0,
            mode: Mode::new(8).unwrap()
        }
    );
}

#[test]
fn infeasible_large_instance_falls_back_greedily() {
    let mut states = swarm_csmpc::scenarios::aggregated(20, 9);
    states[1] = states[0];
    states[1][0] += 0.2;
    let prev = vec![Mode::HOLD; 20];
    let p = CentralProblem {
        pair_weights: None,
        states: &states,
        prev_modes: &prev,
        horizon: 3,
        model: paper_model(),
        cost: paper_cost(),
    };
    let plan = solve(&p).unwrap();
    assert_eq!(plan.status, SolveStatus::InfeasibleFallback);
    assert_eq!(plan.modes.len(), 20);
    assert!(plan.modes.iter().all(|m| m.len() == 3));
}

#[test]
fn angle_infeasibility_is_a_fallback_not_a_panic() {
    // Agent 0 is past its roll bound and no single mode brings it back in one step.
    let states = [
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    let prev = [Mode::HOLD; 2];
    let p = CentralProblem {
        pair_weights: None,
        states: &states,
        prev_modes: &prev,
        horizon: 2,
        model: paper_model(),
        cost: paper_cost(),
    };
    let plan = solve(&p).unwrap();
    assert_eq!(plan.status, SolveStatus::InfeasibleFallback);
    assert!(same(&plan, &solve_brute_force(&p).unwrap()));
}

#[test]
fn bad_input_gives_each_error() {
    let s2 = [[0.0; 6], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]];
    let m2 = [Mode::HOLD; 2];
    let base = CentralProblem {
        pair_weights: None,
        states: &s2,
        prev_modes: &m2,
        horizon: 2,
        model: paper_model(),
        cost: paper_cost(),
    };
    let m1 = [Mode::HOLD; 1];
    let s1 = [[0.0; 6]];
    type Check = fn(&CentralError) -> bool;
    let cases: Vec<(CentralProblem, Check)> = vec![
        (
            CentralProblem {
                prev_modes: &m1,
                ..base
            },
            |e| {
                matches!(
                    e,
                    CentralError::LengthMismatch {
                        states: 2,
                        prev_modes: 1
                    }
                )
            },
        ),
        (
            CentralProblem {
                pair_weights: None,
                states: &s1,
                prev_modes: &m1,
                ..base
            },
            |e| matches!(e, CentralError::TooFewAgents(1)),
        ),
        (
            CentralProblem {
                pair_weights: None,
                states: &[],
                prev_modes: &[],
                ..base
            },
            |e| matches!(e, CentralError::TooFewAgents(0)),
        ),
        (CentralProblem { horizon: 0, ..base }, |e| {
            matches!(e, CentralError::ZeroHorizon)
        }),
        (
            CentralProblem {
                model: ModelParams {
                    dt: 0.0,
                    ..paper_model()
                },
                ..base
            },
            |e| matches!(e, CentralError::InvalidParameter(_)),
        ),
        (
            CentralProblem {
                model: ModelParams {
                    vbar: f64::NAN,
                    ..paper_model()
                },
                ..base
            },
            |e| matches!(e, CentralError::InvalidParameter(_)),
        ),
        (
            CentralProblem {
                cost: PairCost::new(0.4, 0.5),
                ..base
            },
            |e| matches!(e, CentralError::InvalidParameter(_)),
        ),
    ];
    for (p, ok) in &cases {
        let e1 = solve(p).unwrap_err();
        let e2 = solve_brute_force(p).unwrap_err();
        assert!(ok(&e1), "{e1:?}");
        assert_eq!(e1, e2);
        assert!(!e1.to_string().is_empty());
    }
    let nan = [[0.0; 6], [1.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]];
    let e = solve(&CentralProblem {
        pair_weights: None,
        states: &nan,
        ..base
    })
    .unwrap_err();
    assert_eq!(e, CentralError::NonFiniteState(1));
    // Brute force refuses what it cannot enumerate; solve does not.
    let big = swarm_csmpc::scenarios::aggregated(20, 1);
    let bm = vec![Mode::HOLD; 20];
    let p = CentralProblem {
        pair_weights: None,
        states: &big,
        prev_modes: &bm,
        horizon: 3,
        ..base
    };
    assert!(matches!(
        solve_brute_force(&p),
        Err(CentralError::TooLarge {
            schedules: 13_997_521
        })
    ));
    assert!(solve(&p).is_ok());
}

/// Paper parameters on realistic configurations (a small aggregated cluster
/// and a spread swarm), with random previous modes, against the brute force.
#[test]
fn matches_brute_force_on_paper_scenarios() {
    let mut rng = SplitMix::new(77);
    for seed in 0..6 {
        for (n, horizon) in [(8, 2), (5, 3)] {
            for states in [
                swarm_csmpc::scenarios::aggregated(n, seed),
                swarm_csmpc::scenarios::spread(n, seed),
            ] {
                let prev: Vec<Mode> = (0..n).map(|_| Mode::ALL[rng.below(13)]).collect();
                let p = CentralProblem {
                    pair_weights: None,
                    states: &states,
                    prev_modes: &prev,
                    horizon,
                    model: paper_model(),
                    cost: paper_cost(),
                };
                let fast = solve(&p).unwrap();
                let slow = solve_brute_force(&p).unwrap();
                assert!(
                    same(&fast, &slow),
                    "seed {seed} n {n}: {:?} vs {:?}",
                    fast.schedule(&prev),
                    slow.schedule(&prev)
                );
                assert!(
                    fast.nodes * 5 < slow.nodes,
                    "search visited {} of {} schedules",
                    fast.nodes,
                    slow.nodes
                );
            }
        }
    }
}

/// A short closed loop (receding horizon: apply the first modes, feed them
/// back as `prev_modes`), checked step by step against the brute force.
#[test]
fn closed_loop_matches_brute_force() {
    let n = 4;
    let mut states = swarm_csmpc::scenarios::spread(n, 3);
    // Shrink the spread swarm so that it aggregates within the loop.
    for x in &mut states {
        for c in &mut x[..3] {
            *c *= 0.3;
        }
    }
    let mut model = paper_model();
    model.dt = 0.1;
    model.vbar = 0.5;
    let mut prev = vec![Mode::HOLD; n];
    for _ in 0..40 {
        let p = CentralProblem {
            pair_weights: None,
            states: &states,
            prev_modes: &prev,
            horizon: 2,
            model,
            cost: paper_cost(),
        };
        let fast = solve(&p).unwrap();
        assert!(same(&fast, &solve_brute_force(&p).unwrap()));
        for i in 0..n {
            prev[i] = fast.modes[i][0];
            states[i] = fast.predicted[i][0];
        }
    }
}

/// A larger cross-check (n = 12, N = 3: 3 048 625 schedules), too slow for
/// the default run: `cargo test --release -p swarm-csmpc -- --ignored`.
#[test]
#[ignore]
fn matches_brute_force_n12_h3() {
    let mut rng = SplitMix::new(5);
    for seed in 0..2 {
        for states in [
            swarm_csmpc::scenarios::aggregated(12, seed),
            swarm_csmpc::scenarios::spread(12, seed),
        ] {
            let prev: Vec<Mode> = (0..12).map(|_| Mode::ALL[rng.below(13)]).collect();
            let p = CentralProblem {
                pair_weights: None,
                states: &states,
                prev_modes: &prev,
                horizon: 3,
                model: paper_model(),
                cost: paper_cost(),
            };
            let fast = solve(&p).unwrap();
            let slow = solve_brute_force(&p).unwrap();
            assert!(
                same(&fast, &slow),
                "seed {seed}: {:?} vs {:?}",
                fast.schedule(&prev),
                slow.schedule(&prev)
            );
        }
    }
}

/// Paper parameters in closed loop: 150 cSMPC steps from a spread start (so
/// every agent is moving along a mode cSMPC chose), then each of the next
/// steps checked against the brute force (n = 5, N = 3).
#[test]
fn closed_loop_paper_parameters_match_brute_force() {
    let n = 5;
    let mut states = swarm_csmpc::scenarios::spread(n, 11);
    let mut prev = vec![Mode::HOLD; n];
    for k in 0..156 {
        let p = CentralProblem {
            pair_weights: None,
            states: &states,
            prev_modes: &prev,
            horizon: 3,
            model: paper_model(),
            cost: paper_cost(),
        };
        let fast = solve(&p).unwrap();
        if k >= 150 {
            assert!(same(&fast, &solve_brute_force(&p).unwrap()), "step {k}");
        }
        for i in 0..n {
            prev[i] = fast.modes[i][0];
            states[i] = fast.predicted[i][0];
        }
    }
    assert!(
        prev.iter().all(|m| !m.keeps_position()),
        "agents should be moving: {prev:?}"
    );
}

//! Fuzzing the message validator: arbitrary plans and state broadcasts (any
//! bytes in every field, NaN and infinities included) never panic, and every
//! malformed one is refused; single-field corruptions of a valid plan are all
//! refused. Case count: `SWARM_FUZZ_CASES` (default 3000; the fuzz command
//! uses 100000, see README).

use proptest::prelude::*;
use swarm_ipc::validate::{check_plan, check_state};
use swarm_ipc::{AgentStateMsg, PlanMsg, SwarmStateMsg};
use swarm_model::{step, Mode, ModelParams};

fn cases() -> u32 {
    std::env::var("SWARM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000)
}

fn f64_any() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        Just(f64::NAN),
        Just(f64::INFINITY),
        -10.0f64..10.0
    ]
}

fn plan_any() -> impl Strategy<Value = PlanMsg> {
    (
        any::<u64>(),
        0u32..8,
        0u32..10,
        any::<u8>(),
        prop::array::uniform8(0u8..16),
        f64_any(),
        f64_any(),
        prop::array::uniform6(f64_any()),
        prop::array::uniform8(prop::array::uniform6(f64_any())),
    )
        .prop_map(
            |(step, agent, horizon, status, modes, t, c, state, predicted)| {
                let mut p = PlanMsg::hello(agent);
                p.step = step % 4;
                p.horizon = horizon;
                p.status = status;
                p.modes = modes;
                p.solve_time_s = t;
                p.cost = c;
                p.state = state;
                p.predicted = predicted;
                p
            },
        )
}

/// A valid plan of agent 2 at step 1 from state x.
fn valid(x: [f64; 6], modes: [u8; 3]) -> PlanMsg {
    let model = ModelParams::default();
    let mut p = PlanMsg::hello(2);
    p.step = 1;
    p.horizon = 3;
    p.state = x;
    let mut s = x;
    for (t, &m) in modes.iter().enumerate() {
        p.modes[t] = m;
        s = step(&s, Mode::new(m).unwrap(), &model);
        p.predicted[t] = s;
    }
    p.solve_time_s = 1e-5;
    p.cost = 1.0;
    p
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_plans_never_panic_and_are_refused(p in plan_any()) {
        let x = [0.5, -0.25, 1.0, 0.0, 0.0, 0.0];
        // An arbitrary plan can only pass if it is exactly an honest rollout from x.
        if check_plan(&p, 2, 1, 3, &x, &ModelParams::default()).is_ok() {
            let modes = [p.modes[0], p.modes[1], p.modes[2]];
            prop_assert_eq!(p, valid(x, modes));
        }
    }

    #[test]
    fn corrupting_one_field_of_a_valid_plan_is_refused(
        m in prop::array::uniform3(1u8..=13),
        field in 0usize..8,
        noise in 1e-9f64..1.0,
    ) {
        let x = [0.1, 0.2, 0.3, 0.05, -0.05, 1.0];
        let model = ModelParams::default();
        let good = valid(x, m);
        prop_assert!(check_plan(&good, 2, 1, 3, &x, &model).is_ok());
        let mut bad = good;
        match field {
            0 => bad.agent = 3,
            1 => bad.step = 2,
            2 => bad.horizon = 2,
            3 => bad.modes[1] = 14,
            4 => bad.modes[5] = 1,
            5 => bad.predicted[2][0] += noise,
            6 => bad.state[1] -= noise,
            _ => bad.solve_time_s = f64::NAN,
        }
        prop_assert!(check_plan(&bad, 2, 1, 3, &x, &model).is_err());
    }

    #[test]
    fn arbitrary_state_broadcasts_never_panic(
        n in 0u32..300,
        horizon in 0u32..10,
        command in 0u32..4,
        status in 0u8..4,
        v in f64_any(),
        flags in 0u8..8,
        wake_target in 0usize..256,
        wake_from in 0usize..5,
        with_wake in proptest::bool::ANY,
    ) {
        let mut m = SwarmStateMsg::ZERO;
        m.n_agents = n;
        m.horizon = horizon;
        m.command = command;
        let mut a = AgentStateMsg::ZERO;
        a.status = status;
        a.state[2] = v;
        a.flags = flags;
        for e in m.agents.iter_mut().take(5) {
            *e = a;
        }
        if with_wake {
            m.agents[wake_from].add_wake(wake_target);
        }
        let wake_ok = !with_wake || (wake_target < 5 && wake_target != wake_from);
        let ok = check_state(&m, 5, 3).is_ok();
        prop_assert_eq!(
            ok,
            n == 5
                && (horizon == 3 || command == 1)
                && command <= 1
                && status <= 1
                && v.is_finite()
                && flags <= 3
                && wake_ok
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases()))]

    /// The obstacles of a broadcast: accepted exactly when there are at
    /// most MAX_OBSTACLES, every number of the meaningful ones is finite
    /// and every radius is positive.
    #[test]
    fn obstacle_entries_are_checked(
        count in 0u32..12,
        radius in f64_any(),
        centre in f64_any(),
        velocity in f64_any(),
        which in 0usize..8,
    ) {
        let mut m = SwarmStateMsg::ZERO;
        m.n_agents = 5;
        m.horizon = 3;
        let good = swarm_ipc::ObstacleMsg {
            centre: [1.0, 2.0, 3.0],
            velocity: [0.0, 0.1, 0.0],
            radius: 0.5,
            _pad: 0,
        };
        for o in m.obstacles.iter_mut() {
            *o = good;
        }
        m.n_obstacles = count;
        let bad = &mut m.obstacles[which];
        bad.radius = radius;
        bad.centre[1] = centre;
        bad.velocity[2] = velocity;
        let meaningful = (which as u32) < count;
        let entry_ok = radius.is_finite() && radius > 0.0 && centre.is_finite() && velocity.is_finite();
        let ok = check_state(&m, 5, 3).is_ok();
        prop_assert_eq!(
            ok,
            count as usize <= swarm_ipc::MAX_OBSTACLES && (!meaningful || entry_ok)
        );
    }
}

//! Enumeration of every schedule in lexicographic order (the reference
//! solver and the exact infeasible fallback), and the greedy max-min
//! fallback for problems too large to enumerate.

use crate::{plan_cost, plan_feasible, plan_min_distance, Choice, Ctx};
use swarm_model::{step, Mode, State};

pub(crate) struct Enumeration {
    /// Least-cost feasible schedule (lexicographically first among equals).
    pub best_schedule: Option<Vec<Choice>>,
    /// Schedule maximising the minimum predicted distance (first among equals).
    pub maxmin_schedule: Vec<Choice>,
    /// Schedules enumerated.
    pub count: u64,
}

struct Walk<'c, 'a> {
    ctx: &'c Ctx<'a>,
    sched: Vec<Choice>,
    flat: Vec<State>,
    best: Option<(f64, Vec<Choice>)>,
    maxmin: Option<(f64, Vec<Choice>)>,
    count: u64,
}

/// Every schedule, in lexicographic order; strict comparisons keep the first
/// of equals.
pub(crate) fn enumerate(ctx: &Ctx) -> Enumeration {
    let mut w = Walk {
        ctx,
        sched: Vec::with_capacity(ctx.h),
        flat: Vec::with_capacity(ctx.h * ctx.n),
        best: None,
        maxmin: None,
        count: 0,
    };
    let modes = ctx.prev.to_vec();
    let x = ctx.x0.to_vec();
    w.rec(&x, &modes);
    Enumeration {
        best_schedule: w.best.map(|b| b.1),
        maxmin_schedule: w.maxmin.map(|b| b.1).expect("at least one schedule"),
        count: w.count,
    }
}

impl Walk<'_, '_> {
    fn rec(&mut self, x: &[State], modes: &[Mode]) {
        let ctx = self.ctx;
        let n = ctx.n;
        if self.sched.len() == ctx.h {
            self.leaf();
            return;
        }
        // Keep, then (agent ascending, mode index ascending).
        let mut choices = Vec::with_capacity(1 + 12 * n);
        choices.push(Choice::Keep);
        for (agent, &cur) in modes.iter().enumerate() {
            for mode in Mode::ALL {
                if mode != cur {
                    choices.push(Choice::Switch { agent, mode });
                }
            }
        }
        let mut m2 = modes.to_vec();
        let mut x2 = vec![[0.0; 6]; n];
        for c in choices {
            m2.copy_from_slice(modes);
            if let Choice::Switch { agent, mode } = c {
                m2[agent] = mode;
            }
            for a in 0..n {
                x2[a] = step(&x[a], m2[a], &ctx.model);
            }
            self.sched.push(c);
            let len = self.flat.len();
            self.flat.extend_from_slice(&x2);
            self.rec(&x2, &m2);
            self.flat.truncate(len);
            self.sched.pop();
        }
    }

    fn leaf(&mut self) {
        let ctx = self.ctx;
        self.count += 1;
        if plan_feasible(ctx, &self.flat) {
            let j = plan_cost(ctx, &self.flat);
            if self.best.as_ref().is_none_or(|b| j < b.0) {
                self.best = Some((j, self.sched.clone()));
            }
        }
        let d = plan_min_distance(&self.flat, ctx.n);
        if self.maxmin.as_ref().is_none_or(|b| d > b.0) {
            self.maxmin = Some((d, self.sched.clone()));
        }
    }
}

/// Greedy max-min fallback: at each step the first choice (in the crate's
/// order) maximising the minimum predicted distance of "this choice, then
/// nobody changes again". Returns the schedule and the candidates evaluated.
pub(crate) fn greedy_maxmin(ctx: &Ctx) -> (Vec<Choice>, u64) {
    let n = ctx.n;
    let mut sched: Vec<Choice> = Vec::with_capacity(ctx.h);
    let mut count = 0u64;
    for _ in 0..ctx.h {
        let modes_now = modes_after(ctx, &sched);
        let mut best: Option<(f64, Choice)> = None;
        let mut cands = vec![Choice::Keep];
        for (agent, &cur) in modes_now.iter().enumerate() {
            for mode in Mode::ALL {
                if mode != cur {
                    cands.push(Choice::Switch { agent, mode });
                }
            }
        }
        let mut trial = sched.clone();
        for c in cands {
            trial.truncate(sched.len());
            trial.push(c);
            while trial.len() < ctx.h {
                trial.push(Choice::Keep);
            }
            let (_, flat) = crate::simulate(ctx, &trial);
            count += 1;
            let d = plan_min_distance(&flat, n);
            if best.is_none_or(|b| d > b.0) {
                best = Some((d, c));
            }
        }
        sched.push(best.expect("Keep is always a candidate").1);
    }
    (sched, count)
}

/// Modes in force after a partial schedule.
fn modes_after(ctx: &Ctx, sched: &[Choice]) -> Vec<Mode> {
    let mut m = ctx.prev.to_vec();
    for c in sched {
        if let Choice::Switch { agent, mode } = *c {
            m[agent] = mode;
        }
    }
    m
}

//! The control Lyapunov function of the paper (§III, eqs. 6-7).
//!
//! For a pair of UAVs at distance `d`, with reference distance `dbar` and
//! lower bound `dlow` (`l < dlow < dbar - 2 vbar T`):
//!
//! ```text
//! e      = d - dbar
//! gamma  = 1                                   if d >= dbar
//!        = (dbar - dlow)^2 / (d - dlow)^2      if d <  dbar      (eq. 7)
//! V_ij   = gamma * e^2 / 2                                        (eq. 6)
//! ```
//!
//! `gamma` is continuous at `d = dbar` (both branches give 1) and grows
//! without bound as `d -> dlow`, so `V_ij` is a barrier against collisions.
//! `V_ij` is decreasing on `(dlow, dbar]` and increasing on `[dbar, inf)`,
//! with minimum 0 at `dbar`; [`PairCost::min_over`] uses that shape to give
//! the exact minimum over an interval of distances, which the solvers use as
//! a rigorous lower bound when they prune.

/// The pair cost of eqs. 6-7 with its two distances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairCost {
    /// Reference distance dbar (m).
    pub dbar: f64,
    /// Distance lower bound dlow (m).
    pub dlow: f64,
    /// `(dbar - dlow)^2`, kept to save a multiplication per evaluation.
    scale: f64,
}

impl PairCost {
    /// A pair cost for reference `dbar` and lower bound `dlow < dbar`.
    pub fn new(dbar: f64, dlow: f64) -> PairCost {
        let g = dbar - dlow;
        PairCost {
            dbar,
            dlow,
            scale: g * g,
        }
    }

    /// The weight gamma of eq. 7. Defined for `d > dlow`; at or below
    /// `dlow` it returns `+inf`.
    #[inline]
    pub fn gamma(&self, d: f64) -> f64 {
        if d >= self.dbar {
            1.0
        } else if d > self.dlow {
            let q = d - self.dlow;
            self.scale / (q * q)
        } else {
            f64::INFINITY
        }
    }

    /// `V_ij = gamma e^2 / 2` of eq. 6 (`+inf` at or below `dlow`).
    #[inline]
    pub fn value(&self, d: f64) -> f64 {
        let e = d - self.dbar;
        if d >= self.dbar {
            0.5 * e * e
        } else if d > self.dlow {
            let q = d - self.dlow;
            0.5 * e * e * self.scale / (q * q)
        } else {
            f64::INFINITY
        }
    }

    /// `dV/dd`, used by the far-field summary and the pruning bounds.
    #[inline]
    pub fn derivative(&self, d: f64) -> f64 {
        let e = d - self.dbar;
        if d >= self.dbar {
            e
        } else if d > self.dlow {
            let q = d - self.dlow;
            // d/dd [ s e^2 / (2 q^2) ] = s e / q^2 - s e^2 / q^3 = s e (q - e) / q^3
            self.scale * e * (q - e) / (q * q * q)
        } else {
            f64::NEG_INFINITY
        }
    }

    /// `d^2V/dd^2`: 1 above dbar; `s c (q - 3e) / q^4` below it, with
    /// `c = dbar - dlow`, `s = c^2`, `q = d - dlow`. Decreasing on
    /// `(dlow, dbar]`, so its largest value over an interval is at the low end.
    #[inline]
    pub fn second_derivative(&self, d: f64) -> f64 {
        if d >= self.dbar {
            1.0
        } else if d > self.dlow {
            let q = d - self.dlow;
            let e = d - self.dbar;
            let c = self.dbar - self.dlow;
            self.scale * c * (q - 3.0 * e) / (q * q * q * q)
        } else {
            f64::INFINITY
        }
    }

    /// `d^3V/dd^3`: 0 above dbar; `s c (12 e - 6 q) / q^5` below it
    /// (negative, with magnitude decreasing in d).
    #[inline]
    pub fn third_derivative(&self, d: f64) -> f64 {
        if d >= self.dbar {
            0.0
        } else if d > self.dlow {
            let q = d - self.dlow;
            let e = d - self.dbar;
            let c = self.dbar - self.dlow;
            self.scale * c * (12.0 * e - 6.0 * q) / (q * q * q * q * q)
        } else {
            f64::NEG_INFINITY
        }
    }

    /// A bound on the norm of the third-derivative tensor of
    /// `p -> V(|p - q|)` for `|p - q|` in `[lo, hi]`, `lo > dlow`:
    /// `|V3| + 6 |V2| / r + 6 |V1| / r^2` (V1, V2, V3 the first three
    /// derivatives of V), each factor at its worst end: `|V3|` and `|V2|`
    /// are largest at `lo`, `|V1|` at an end, `1/r` at `lo`.
    #[inline]
    pub fn third_order_bound_over(&self, lo: f64, hi: f64) -> f64 {
        let v3 = self.third_derivative(lo).abs();
        let v2 = self
            .second_derivative(lo)
            .abs()
            .max(self.second_derivative(hi).abs());
        let v1 = self.derivative(lo).abs().max(self.derivative(hi).abs());
        v3 + 6.0 * v2 / lo + 6.0 * v1 / (lo * lo)
    }

    /// A bound on the spectral norm of the Hessian of `p -> V(|p - q|)` over
    /// all `p` with `|p - q|` in `[lo, hi]`, `lo > dlow`: the Hessian's
    /// eigenvalues are `V''(d)` and `V'(d)/d`, and both magnitudes are
    /// monotone on each side of dbar, so the ends of the interval bound them.
    #[inline]
    pub fn hessian_bound_over(&self, lo: f64, hi: f64) -> f64 {
        let at = |d: f64| {
            self.second_derivative(d)
                .abs()
                .max(self.derivative(d).abs() / d)
        };
        at(lo).max(at(hi))
    }

    /// Exact minimum of `V` over distances in `[lo, hi]`, from its shape
    /// (decreasing then increasing, minimum 0 at `dbar`).
    #[inline]
    pub fn min_over(&self, lo: f64, hi: f64) -> f64 {
        if hi < self.dbar {
            self.value(hi)
        } else if lo > self.dbar {
            self.value(lo)
        } else {
            0.0
        }
    }

    /// Largest `|dV/dd|` over distances in `[lo, hi]` (`lo > dlow`):
    /// `|V'|` grows away from `dbar` on both sides, so it is attained at an end.
    #[inline]
    pub fn max_slope_over(&self, lo: f64, hi: f64) -> f64 {
        self.derivative(lo).abs().max(self.derivative(hi).abs())
    }
}

/// Swarm cost V of eq. 6 over a set of positions (all pairs `i < j`).
pub fn swarm_cost(cost: &PairCost, positions: &[[f64; 3]]) -> f64 {
    let mut v = 0.0;
    for i in 0..positions.len() {
        for j in (i + 1)..positions.len() {
            v += cost.value(distance(&positions[i], &positions[j]));
        }
    }
    v
}

#[inline]
fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    (dx * dx + dy * dy + dz * dz).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: f64 = 0.225;

    fn paper() -> PairCost {
        PairCost::new(3.5 * L, 2.0 * L)
    }

    #[test]
    fn gamma_is_continuous_at_dbar() {
        let c = paper();
        for eps in [1e-6, 1e-9, 1e-12] {
            assert!(
                (c.gamma(c.dbar - eps) - 1.0).abs() < 1e-5,
                "{}",
                c.gamma(c.dbar - eps)
            );
            assert_eq!(c.gamma(c.dbar + eps), 1.0);
        }
        assert_eq!(c.gamma(c.dbar), 1.0);
        assert!((c.value(c.dbar - 1e-9) - c.value(c.dbar + 1e-9)).abs() < 1e-17);
    }

    #[test]
    fn gamma_grows_without_bound_towards_dlow() {
        let c = paper();
        let mut last = 0.0;
        for k in 1..12 {
            let d = c.dlow + 10f64.powi(-k);
            let g = c.gamma(d);
            assert!(g > last, "gamma must increase as d -> dlow");
            last = g;
        }
        assert!(last > 1e20);
        assert_eq!(c.value(c.dlow), f64::INFINITY);
    }

    #[test]
    fn value_matches_eq6() {
        let c = paper();
        let d = 1.0;
        assert!((c.value(d) - 0.5 * (d - c.dbar).powi(2)).abs() < 1e-15);
        let d = 0.6;
        let g = (c.dbar - c.dlow).powi(2) / (d - c.dlow).powi(2);
        assert!((c.value(d) - g * 0.5 * (d - c.dbar).powi(2)).abs() < 1e-15);
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let c = paper();
        for d in [0.5, 0.6, 0.7, 0.78, 0.8, 1.0, 2.0] {
            let h = 1e-6;
            let fd = (c.value(d + h) - c.value(d - h)) / (2.0 * h);
            let an = c.derivative(d);
            assert!(
                (fd - an).abs() <= 1e-6 * (1.0 + an.abs()),
                "d={d}: fd {fd} vs {an}"
            );
        }
    }

    #[test]
    fn second_derivative_matches_finite_difference() {
        let c = paper();
        for d in [0.46, 0.5, 0.6, 0.7, 0.78, 0.8, 1.0, 2.0] {
            let h = 1e-6;
            let fd = (c.derivative(d + h) - c.derivative(d - h)) / (2.0 * h);
            let an = c.second_derivative(d);
            assert!(
                (fd - an).abs() <= 1e-5 * (1.0 + an.abs()),
                "d={d}: fd {fd} vs {an}"
            );
        }
    }

    #[test]
    fn third_derivative_matches_finite_difference() {
        let c = paper();
        for d in [0.46, 0.5, 0.6, 0.7, 0.78, 0.8, 1.0] {
            let h = 1e-6;
            let fd = (c.second_derivative(d + h) - c.second_derivative(d - h)) / (2.0 * h);
            let an = c.third_derivative(d);
            assert!(
                (fd - an).abs() <= 1e-4 * (1.0 + an.abs()),
                "d={d}: fd {fd} vs {an}"
            );
        }
    }

    #[test]
    fn hessian_bound_covers_interval() {
        let c = paper();
        for (lo, hi) in [(0.46, 0.5), (0.7, 0.9), (1.0, 3.0)] {
            let b = c.hessian_bound_over(lo, hi);
            for k in 0..=1000 {
                let d = lo + (hi - lo) * k as f64 / 1000.0;
                assert!(c.second_derivative(d).abs() <= b * (1.0 + 1e-12));
                assert!(c.derivative(d).abs() / d <= b * (1.0 + 1e-12));
            }
        }
    }

    #[test]
    fn min_over_is_the_true_minimum_on_a_grid() {
        let c = paper();
        for (lo, hi) in [
            (0.5, 0.6),
            (0.7, 0.9),
            (0.9, 1.2),
            (0.46, 0.787),
            (0.7876, 0.8),
        ] {
            let mut m = f64::INFINITY;
            for k in 0..=10000 {
                let d = lo + (hi - lo) * k as f64 / 10000.0;
                m = m.min(c.value(d));
            }
            let b = c.min_over(lo, hi);
            assert!(b <= m, "bound {b} above grid min {m}");
            assert!(m - b < 1e-6, "bound {b} far below grid min {m}");
        }
    }
}

/// The numerical outcome of one solve: a status value, never an error
/// (bad input is rejected before a solver runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SolveStatus {
    /// A feasible optimum was found.
    Solved,
    /// No candidate satisfied the constraints; the plan returned maximises
    /// the minimum predicted distance instead (SPEC §3, infeasibility).
    InfeasibleFallback,
}

impl SolveStatus {
    /// Wire code: 0 solved, 1 infeasible fallback.
    pub fn code(self) -> u8 {
        match self {
            SolveStatus::Solved => 0,
            SolveStatus::InfeasibleFallback => 1,
        }
    }

    /// Inverse of [`SolveStatus::code`].
    pub fn from_code(c: u8) -> Option<SolveStatus> {
        match c {
            0 => Some(SolveStatus::Solved),
            1 => Some(SolveStatus::InfeasibleFallback),
            _ => None,
        }
    }
}

//! swarm-packing: equal spheres packed in a sphere, and the reference table
//! `mu_p_opt(n)` used by the swarm packing metric.
//!
//! # The problem
//!
//! For `n` equal spheres of common radius `r` inside the unit sphere (centre
//! at the origin), find centres `c_1..c_n ∈ R^3` solving
//!
//! ```text
//!   maximise  r
//!   s.t.      |c_i - c_j| >= 2 r      for all i < j   (no overlap)
//!             |c_i| + r   <= 1        for all i       (containment)
//! ```
//!
//! The packing density is `n r^3` (sphere volumes over container volume). The
//! best known densities are the reference `mu_p_opt(n)` of the swarm metric
//! `mu_p = n dbar^3 / (2 max_i |p_i - b| + dbar)^3`.
//!
//! # The method ([`pack`])
//!
//! *Penalty energy at a trial radius.* For a fixed trial radius `r_t`,
//!
//! ```text
//!   E(c; r_t) = Σ_{i<j} max(0, 2 r_t - |c_i - c_j|)^2 + Σ_i max(0, |c_i| + r_t - 1)^2
//! ```
//!
//! is `0` exactly when the centres realise `r_t`. `E` is C¹ and piecewise
//! smooth; it is minimised by a small hand-written L-BFGS (memory 8,
//! backtracking Armijo line search). Pair terms are evaluated through a Verlet
//! neighbour list (pairs closer than `2 r_t + skin`, rebuilt when some centre
//! has moved more than `skin / 2`), so an evaluation is `O(n)` instead of
//! `O(n^2)` for large `n`; the energy is nevertheless exact.
//!
//! *Certified radius.* After every minimisation the centres are rescaled by the
//! best factor `s` and the radius they realise is computed exactly:
//! with `d = min_{i<j} |c_i - c_j|` and `M = max_i |c_i|`, the scaling
//! `s = 1 / (M + d/2)` gives `r_cert = min( min_{i<j} |s c_i - s c_j| / 2,
//! min_i (1 - |s c_i|) ) ≈ d / (2M + d)`, shrunk by a few ulps so that
//! [`Packing::verify`] (plain `f64` checks) accepts it. The radius reported is
//! always such a certified radius: a returned packing never overlaps.
//!
//! *Search on the radius (continuation).* Starting from random centres, the
//! trial radius is set to `r_t = r_best (1 + δ)` above the best certified
//! radius so far; if the minimiser improves `r_best` the step is kept,
//! otherwise `δ` shrinks (×0.25), until `δ < tol`. Configurations with room
//! reach `E = 0` and grow; jammed ones settle with tiny overlaps whose
//! certified radius converges to the local optimum.
//!
//! *Global search.* `starts` independent random starts, each followed by
//! `hops` steps of monotonic basin hopping (perturb the best centres by a
//! uniform random displacement of `hop_scale · r` per coordinate, re-run the
//! continuation, keep if better). Every start has its own ChaCha8 stream
//! derived from `(seed, n, start)`, so results are deterministic given the
//! seed and independent of threading.
//!
//! # The reference table ([`reference`](mod@reference))
//!
//! Published best-known values are loaded from the shared CSV and take
//! precedence; every other `n` is computed with [`pack`] and marked
//! [`Provenance::Computed`]. Because an optimal `(n+1)`-packing minus one
//! sphere is an `n`-packing, `r_opt(n) >= r_opt(n+1)`; where the computed
//! `n+1` radius beats the computed `n` radius, the table builder re-optimises
//! the `n+1` packing minus one sphere ([`pack_from`]) and uses that instead.
//!
//! Note: the published values for n = 33..67 are Pfoertner's 2006 records,
//! not proven optima; the optimiser can (and for some `n` does) exceed them
//! with verified packings. Published rows still take precedence in the table.

mod optim;
pub mod reference;

pub use optim::{certify, pack, pack_from, PackOptions};
pub use reference::{
    build_reference, build_reference_with, load_published, parse_reference_csv,
    write_reference_csv, BuildOptions, Provenance, ReferenceError, ReferenceRow, StartSchedule,
    REFERENCE_HEADER,
};

use std::fmt;

/// Errors of the packing optimiser and of [`Packing::verify`].
#[derive(Debug, Clone, PartialEq)]
pub enum PackingError {
    /// `n = 0` spheres were requested; there is nothing to pack.
    ZeroSpheres,
    /// The packing lists `got` centres but claims `expected` spheres.
    CountMismatch { expected: usize, got: usize },
    /// The radius is not a finite positive number.
    BadRadius(f64),
    /// Centre `index` has a non-finite coordinate.
    NonFinite { index: usize },
    /// Sphere `index` sticks out of the unit container: `|c| + r - 1 = excess > 0`.
    OutsideContainer { index: usize, excess: f64 },
    /// Spheres `i` and `j` overlap: `2r - |c_i - c_j| = depth > 0`.
    Overlap { i: usize, j: usize, depth: f64 },
    /// No start produced a configuration with positive certified radius.
    NoFeasiblePacking,
}

impl fmt::Display for PackingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PackingError::ZeroSpheres => write!(f, "cannot pack n = 0 spheres"),
            PackingError::CountMismatch { expected, got } => {
                write!(
                    f,
                    "packing claims {expected} spheres but lists {got} centres"
                )
            }
            PackingError::BadRadius(r) => write!(f, "radius {r} is not finite and positive"),
            PackingError::NonFinite { index } => {
                write!(f, "centre {index} has a non-finite coordinate")
            }
            PackingError::OutsideContainer { index, excess } => write!(
                f,
                "sphere {index} extends {excess:e} beyond the unit container"
            ),
            PackingError::Overlap { i, j, depth } => {
                write!(f, "spheres {i} and {j} overlap by {depth:e}")
            }
            PackingError::NoFeasiblePacking => {
                write!(f, "no start produced a packing with positive radius")
            }
        }
    }
}

impl std::error::Error for PackingError {}

/// `n` equal spheres of radius `radius` with the given centres, inside the
/// unit sphere centred at the origin.
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Number of spheres.
    pub n: usize,
    /// Common radius (container radius is 1).
    pub radius: f64,
    /// Sphere centres, `n` of them.
    pub centres: Vec<[f64; 3]>,
}

fn norm(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    norm(&d)
}

impl Packing {
    /// Packing density `n r^3` (fraction of the container volume filled).
    pub fn density(&self) -> f64 {
        self.n as f64 * self.radius.powi(3)
    }

    /// Checks the packing exactly as evaluated in `f64`: `n` finite centres,
    /// finite positive radius, `|c_i| + r <= 1` for every sphere and
    /// `|c_i - c_j| >= 2r` for every pair (touching is allowed), where
    /// `|x| = sqrt(x·x)` computed in `f64`. Returns the first violation found.
    pub fn verify(&self) -> Result<(), PackingError> {
        if self.n == 0 {
            return Err(PackingError::ZeroSpheres);
        }
        if self.centres.len() != self.n {
            return Err(PackingError::CountMismatch {
                expected: self.n,
                got: self.centres.len(),
            });
        }
        let r = self.radius;
        if !(r.is_finite() && r > 0.0) {
            return Err(PackingError::BadRadius(r));
        }
        for (index, c) in self.centres.iter().enumerate() {
            if !c.iter().all(|v| v.is_finite()) {
                return Err(PackingError::NonFinite { index });
            }
            let reach = norm(c) + r;
            if reach > 1.0 {
                return Err(PackingError::OutsideContainer {
                    index,
                    excess: reach - 1.0,
                });
            }
        }
        for i in 0..self.n {
            for j in (i + 1)..self.n {
                let d = dist(&self.centres[i], &self.centres[j]);
                if d < 2.0 * r {
                    return Err(PackingError::Overlap {
                        i,
                        j,
                        depth: 2.0 * r - d,
                    });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verify_accepts_touching_pair() {
        let p = Packing {
            n: 2,
            radius: 0.5,
            centres: vec![[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]],
        };
        assert_eq!(p.verify(), Ok(()));
        assert!((p.density() - 0.25).abs() < 1e-15);
    }

    #[test]
    fn verify_rejects_bad_shapes() {
        let mut p = Packing {
            n: 2,
            radius: 0.5,
            centres: vec![[0.5, 0.0, 0.0]],
        };
        assert_eq!(
            p.verify(),
            Err(PackingError::CountMismatch {
                expected: 2,
                got: 1
            })
        );
        p.centres.push([f64::NAN, 0.0, 0.0]);
        assert_eq!(p.verify(), Err(PackingError::NonFinite { index: 1 }));
        p.radius = -1.0;
        assert_eq!(p.verify(), Err(PackingError::BadRadius(-1.0)));
    }
}

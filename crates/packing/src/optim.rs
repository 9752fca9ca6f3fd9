//! Penalty-energy packing optimiser: L-BFGS at a trial radius, radius
//! continuation, random multistart and monotonic basin hopping. See the crate
//! docs for the mathematics.

use crate::{Packing, PackingError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of [`pack`].
#[derive(Debug, Clone, PartialEq)]
pub struct PackOptions {
    /// Independent random starts (at least one is always run).
    pub starts: usize,
    /// Master seed; the stream of start `k` for `n` spheres is derived from
    /// `(seed, n, k)`.
    pub seed: u64,
    /// Basin-hopping perturbations tried after each start's local search.
    pub hops: usize,
    /// Basin-hopping displacement per coordinate, in units of the radius.
    pub hop_scale: f64,
    /// Iteration cap of one L-BFGS minimisation.
    pub max_iters: usize,
    /// Relative radius step at which the continuation of a start or a hop
    /// stops (exploration accuracy).
    pub coarse_tol: f64,
    /// Relative radius step at which the final polish of the best start
    /// stops.
    pub tol: f64,
}

impl Default for PackOptions {
    fn default() -> Self {
        PackOptions {
            starts: 16,
            seed: 0,
            hops: 8,
            hop_scale: 0.4,
            max_iters: 1000,
            coarse_tol: 1e-6,
            tol: 1e-10,
        }
    }
}

/// Below this `n` the energy simply loops over all pairs.
const ALL_PAIRS_BELOW: usize = 48;
/// L-BFGS memory.
const MEMORY: usize = 8;

fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn stream(seed: u64, n: usize, k: u64) -> ChaCha8Rng {
    let h = splitmix64(splitmix64(splitmix64(seed) ^ n as u64) ^ k);
    ChaCha8Rng::seed_from_u64(h)
}

#[inline]
fn p3(x: &[f64], i: usize) -> [f64; 3] {
    [x[3 * i], x[3 * i + 1], x[3 * i + 2]]
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(u, v)| u * v).sum()
}

/// The penalty energy `E(c; r)` with a Verlet neighbour list.
struct Energy {
    n: usize,
    r: f64,
    skin: f64,
    pairs: Vec<(u32, u32)>,
    refpos: Vec<f64>,
    all_pairs: bool,
}

impl Energy {
    fn new(n: usize) -> Self {
        let all_pairs = n < ALL_PAIRS_BELOW;
        let mut pairs = Vec::new();
        if all_pairs {
            for i in 0..n {
                for j in (i + 1)..n {
                    pairs.push((i as u32, j as u32));
                }
            }
        }
        Energy {
            n,
            r: 0.0,
            skin: 0.0,
            pairs,
            refpos: vec![0.0; 3 * n],
            all_pairs,
        }
    }

    fn set_radius(&mut self, r: f64, x: &[f64]) {
        self.r = r;
        self.skin = 0.6 * r;
        self.rebuild(x);
    }

    fn rebuild(&mut self, x: &[f64]) {
        if self.all_pairs {
            return;
        }
        self.refpos.copy_from_slice(x);
        self.pairs.clear();
        let cut = 2.0 * self.r + self.skin;
        let cut2 = cut * cut;
        for i in 0..self.n {
            let a = p3(x, i);
            for j in (i + 1)..self.n {
                let b = p3(x, j);
                let d2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2);
                if d2 < cut2 {
                    self.pairs.push((i as u32, j as u32));
                }
            }
        }
    }

    /// Rebuilds the list if some centre moved more than `skin / 2` since the
    /// last build, which keeps every pair closer than `2r` in the list.
    fn refresh(&mut self, x: &[f64]) {
        if self.all_pairs {
            return;
        }
        let lim2 = (0.5 * self.skin).powi(2);
        let moved = x
            .chunks_exact(3)
            .zip(self.refpos.chunks_exact(3))
            .any(|(a, b)| {
                (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2) > lim2
            });
        if moved {
            self.rebuild(x);
        }
    }

    /// Energy at `x`; writes the gradient into `g`.
    fn eval(&mut self, x: &[f64], g: &mut [f64]) -> f64 {
        self.refresh(x);
        g.fill(0.0);
        let r = self.r;
        let mut e = 0.0;
        for i in 0..self.n {
            let c = p3(x, i);
            let rr = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            let v = rr + r - 1.0;
            if v > 0.0 {
                e += v * v;
                if rr > 0.0 {
                    let f = 2.0 * v / rr;
                    for k in 0..3 {
                        g[3 * i + k] += f * c[k];
                    }
                }
            }
        }
        let two_r = 2.0 * r;
        let lim2 = two_r * two_r;
        for &(i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            let dx = [
                x[3 * i] - x[3 * j],
                x[3 * i + 1] - x[3 * j + 1],
                x[3 * i + 2] - x[3 * j + 2],
            ];
            let d2 = dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2];
            if d2 < lim2 {
                let d = d2.sqrt();
                let v = two_r - d;
                e += v * v;
                if d > 0.0 {
                    let f = -2.0 * v / d;
                    for k in 0..3 {
                        g[3 * i + k] += f * dx[k];
                        g[3 * j + k] -= f * dx[k];
                    }
                }
            }
        }
        e
    }
}

/// Scratch space of the L-BFGS minimiser.
struct Lbfgs {
    s: Vec<Vec<f64>>,
    y: Vec<Vec<f64>>,
    rho: Vec<f64>,
    alpha: Vec<f64>,
    g: Vec<f64>,
    gn: Vec<f64>,
    xn: Vec<f64>,
    d: Vec<f64>,
}

impl Lbfgs {
    fn new(dim: usize) -> Self {
        Lbfgs {
            s: Vec::with_capacity(MEMORY),
            y: Vec::with_capacity(MEMORY),
            rho: Vec::with_capacity(MEMORY),
            alpha: vec![0.0; MEMORY],
            g: vec![0.0; dim],
            gn: vec![0.0; dim],
            xn: vec![0.0; dim],
            d: vec![0.0; dim],
        }
    }

    /// Minimises `en` from `x` (in place) until the energy is at most `e_ok`,
    /// the gradient vanishes (relative to `sqrt(E)`), progress stalls, or
    /// `max_iters`; returns the final energy.
    fn minimise(&mut self, en: &mut Energy, x: &mut [f64], max_iters: usize, e_ok: f64) -> f64 {
        self.s.clear();
        self.y.clear();
        self.rho.clear();
        let mut f = en.eval(x, &mut self.g);
        let mut stall = 0usize;
        for _ in 0..max_iters {
            if f <= e_ok {
                break;
            }
            let ginf = self.g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if ginf <= 1e-7 * f.sqrt() || ginf == 0.0 {
                break;
            }
            // Two-loop recursion: d = -H g.
            self.d.copy_from_slice(&self.g);
            let m = self.s.len();
            for k in (0..m).rev() {
                let a = self.rho[k] * dot(&self.s[k], &self.d);
                self.alpha[k] = a;
                for (di, yi) in self.d.iter_mut().zip(&self.y[k]) {
                    *di -= a * yi;
                }
            }
            let gamma = if m > 0 {
                dot(&self.s[m - 1], &self.y[m - 1]) / dot(&self.y[m - 1], &self.y[m - 1])
            } else {
                // First step moves no centre by more than a tenth of a radius.
                0.1 * en.r / ginf
            };
            for di in self.d.iter_mut() {
                *di *= gamma;
            }
            for k in 0..m {
                let b = self.rho[k] * dot(&self.y[k], &self.d);
                let a = self.alpha[k];
                for (di, si) in self.d.iter_mut().zip(&self.s[k]) {
                    *di += (a - b) * si;
                }
            }
            for di in self.d.iter_mut() {
                *di = -*di;
            }
            let mut dg = dot(&self.d, &self.g);
            if dg >= 0.0 {
                let sc = 0.1 * en.r / ginf;
                for (di, gi) in self.d.iter_mut().zip(&self.g) {
                    *di = -sc * gi;
                }
                dg = dot(&self.d, &self.g);
                self.s.clear();
                self.y.clear();
                self.rho.clear();
            }
            // Backtracking Armijo line search.
            let mut step = 1.0;
            let mut fnew = f;
            let mut ok = false;
            for _ in 0..40 {
                for ((xn, xi), di) in self.xn.iter_mut().zip(x.iter()).zip(&self.d) {
                    *xn = xi + step * di;
                }
                fnew = en.eval(&self.xn, &mut self.gn);
                if fnew <= f + 1e-4 * step * dg {
                    ok = true;
                    break;
                }
                step *= 0.5;
            }
            if !ok {
                if self.s.is_empty() {
                    break;
                }
                self.s.clear();
                self.y.clear();
                self.rho.clear();
                continue;
            }
            // Update the memory with s = step d, y = g_new - g.
            let (mut sv, mut yv) = if self.s.len() == MEMORY {
                self.rho.remove(0);
                (self.s.remove(0), self.y.remove(0))
            } else {
                (vec![0.0; x.len()], vec![0.0; x.len()])
            };
            for k in 0..x.len() {
                sv[k] = self.xn[k] - x[k];
                yv[k] = self.gn[k] - self.g[k];
            }
            let sy = dot(&sv, &yv);
            if sy > 0.0 {
                self.rho.push(1.0 / sy);
                self.s.push(sv);
                self.y.push(yv);
            }
            x.copy_from_slice(&self.xn);
            std::mem::swap(&mut self.g, &mut self.gn);
            if f - fnew <= 1e-13 * f {
                stall += 1;
                if stall >= 10 {
                    f = fnew;
                    break;
                }
            } else {
                stall = 0;
            }
            f = fnew;
        }
        f
    }
}

/// Rescales flat centres `x` in place by the best factor and returns the
/// radius they then realise (shrunk by a relative `1e-14` so that the plain
/// `f64` checks of [`Packing::verify`] hold), or `0` if degenerate.
fn certify_flat(x: &mut [f64]) -> f64 {
    let n = x.len() / 3;
    if n == 0 || !x.iter().all(|v| v.is_finite()) {
        return 0.0;
    }
    if n == 1 {
        x.fill(0.0);
        return 1.0;
    }
    let norms = |x: &[f64]| -> f64 {
        x.chunks_exact(3)
            .map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt())
            .fold(0.0f64, f64::max)
    };
    let dmin = |x: &[f64]| -> f64 {
        let mut m = f64::INFINITY;
        for i in 0..n {
            let a = p3(x, i);
            for j in (i + 1)..n {
                let b = p3(x, j);
                let d2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2);
                m = m.min(d2);
            }
        }
        m.sqrt()
    };
    let big_m = norms(x);
    let d = dmin(x);
    if !(d > 0.0 && d.is_finite()) {
        return 0.0;
    }
    let s = 1.0 / (big_m + 0.5 * d);
    for v in x.iter_mut() {
        *v *= s;
    }
    let r = (0.5 * dmin(x)).min(1.0 - norms(x));
    if r > 0.0 {
        r * (1.0 - 1e-14)
    } else {
        0.0
    }
}

/// The certified packing of the given centres: rescaled by the best factor,
/// with the largest radius (up to a few ulps) they realise without overlap.
/// The result always passes [`Packing::verify`]; `None` if the centres are
/// empty, non-finite or coincident.
pub fn certify(centres: &[[f64; 3]]) -> Option<Packing> {
    let mut x: Vec<f64> = centres.iter().flat_map(|c| c.iter().copied()).collect();
    let r = certify_flat(&mut x);
    if r <= 0.0 {
        return None;
    }
    let mut p = Packing {
        n: centres.len(),
        radius: r,
        centres: x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    };
    for _ in 0..64 {
        if p.verify().is_ok() {
            return Some(p);
        }
        p.radius *= 1.0 - 1e-13;
    }
    None
}

/// One optimisation state: best (scaled) centres and their certified radius.
struct Search<'a> {
    opts: &'a PackOptions,
    en: Energy,
    lb: Lbfgs,
}

impl Search<'_> {
    /// Radius continuation from `x`, starting with trial radius `r_t` and
    /// relative step `delta`. Returns the best certified radius and centres.
    ///
    /// Each minimisation may stop once the energy is below
    /// `(δ r_t / 4)^2`: then every overlap is below `δ r_t / 4` and the
    /// certified radius still improves on the best.
    fn continuation(
        &mut self,
        mut x: Vec<f64>,
        mut r_t: f64,
        mut delta: f64,
        tol: f64,
    ) -> (f64, Vec<f64>) {
        let mut best_x = x.clone();
        let mut best_r = certify_flat(&mut best_x);
        let tol = tol.max(1e-15);
        let mut rounds = 0usize;
        loop {
            rounds += 1;
            self.en.set_radius(r_t, &x);
            let e_ok = (0.25 * delta * r_t).powi(2);
            self.lb
                .minimise(&mut self.en, &mut x, self.opts.max_iters.max(1), e_ok);
            let rc = certify_flat(&mut x);
            if rc > best_r * (1.0 + 1e-14) {
                best_r = rc;
                best_x.copy_from_slice(&x);
            } else {
                delta *= 0.25;
                x.copy_from_slice(&best_x);
            }
            if delta < tol || best_r <= 0.0 || rounds > 400 {
                break;
            }
            r_t = best_r * (1.0 + delta);
        }
        (best_r, best_x)
    }

    /// Random start followed by basin hopping.
    fn start(&mut self, n: usize, rng: &mut ChaCha8Rng) -> (f64, Vec<f64>) {
        let r0 = (0.5 / n as f64).cbrt();
        let rad = (1.0 - r0).max(0.1);
        let mut x = Vec::with_capacity(3 * n);
        while x.len() < 3 * n {
            let p: [f64; 3] = [
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            ];
            if p[0] * p[0] + p[1] * p[1] + p[2] * p[2] <= 1.0 {
                x.extend(p.iter().map(|v| v * rad));
            }
        }
        let (r, x) = self.continuation(x, r0, 0.05, self.opts.coarse_tol);
        self.hop(r, x, rng)
    }

    /// Final high-accuracy continuation (down to `opts.tol`) of the best
    /// centres; keeps `x` if it does not improve.
    fn polish(&mut self, r: f64, x: Vec<f64>) -> Vec<f64> {
        let d0 = self.opts.coarse_tol.max(self.opts.tol);
        let (rp, xp) = self.continuation(x.clone(), r * (1.0 + d0), d0, self.opts.tol);
        if rp > r {
            xp
        } else {
            x
        }
    }

    /// Monotonic basin hopping from `(r, x)`.
    fn hop(&mut self, mut r: f64, mut x: Vec<f64>, rng: &mut ChaCha8Rng) -> (f64, Vec<f64>) {
        for _ in 0..self.opts.hops {
            let a = self.opts.hop_scale * r;
            let y: Vec<f64> = x.iter().map(|v| v + rng.gen_range(-a..=a)).collect();
            let (rh, xh) = self.continuation(y, r * 1.01, 0.01, self.opts.coarse_tol);
            if rh > r * (1.0 + 1e-12) {
                r = rh;
                x = xh;
            }
        }
        (r, x)
    }
}

fn to_packing(n: usize, x: &[f64]) -> Result<Packing, PackingError> {
    let centres: Vec<[f64; 3]> = x.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    match certify(&centres) {
        Some(p) if p.n == n => Ok(p),
        _ => Err(PackingError::NoFeasiblePacking),
    }
}

/// Packs `n` equal spheres into the unit sphere, maximising their radius.
///
/// Runs `opts.starts` (at least 1) seeded random starts, each with
/// `opts.hops` basin-hopping steps, and returns the best. The returned packing
/// is certified (it passes [`Packing::verify`]). `n = 1` is solved exactly.
pub fn pack(n: usize, opts: &PackOptions) -> Result<Packing, PackingError> {
    if n == 0 {
        return Err(PackingError::ZeroSpheres);
    }
    if n == 1 {
        return Ok(Packing {
            n: 1,
            radius: 1.0,
            centres: vec![[0.0; 3]],
        });
    }
    let mut search = Search {
        opts,
        en: Energy::new(n),
        lb: Lbfgs::new(3 * n),
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    for k in 0..opts.starts.max(1) {
        let mut rng = stream(opts.seed, n, k as u64);
        let (r, x) = search.start(n, &mut rng);
        if best.as_ref().is_none_or(|(rb, _)| r > *rb) {
            best = Some((r, x));
        }
    }
    match best {
        Some((r, x)) if r > 0.0 => {
            let x = search.polish(r, x);
            to_packing(n, &x)
        }
        _ => Err(PackingError::NoFeasiblePacking),
    }
}

/// Local optimisation from given centres: radius continuation, then
/// `opts.hops` basin-hopping steps (stream derived from `(opts.seed, n)`).
/// Never returns a smaller radius than the certified radius of `initial`.
pub fn pack_from(initial: &[[f64; 3]], opts: &PackOptions) -> Result<Packing, PackingError> {
    let n = initial.len();
    if n == 0 {
        return Err(PackingError::ZeroSpheres);
    }
    if n == 1 {
        return pack(1, opts);
    }
    let x0: Vec<f64> = initial.iter().flat_map(|c| c.iter().copied()).collect();
    let mut xc = x0.clone();
    let r0 = certify_flat(&mut xc);
    if r0 <= 0.0 {
        return Err(PackingError::NoFeasiblePacking);
    }
    let mut search = Search {
        opts,
        en: Energy::new(n),
        lb: Lbfgs::new(3 * n),
    };
    let (r1, x1) = search.continuation(xc.clone(), r0 * 1.01, 0.01, opts.coarse_tol);
    let (r, x) = if r1 > r0 { (r1, x1) } else { (r0, xc) };
    let mut rng = stream(opts.seed, n, u64::MAX);
    let (r, x) = search.hop(r, x, &mut rng);
    let x = search.polish(r, x);
    to_packing(n, &x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_matches_finite_differences() {
        let n = 60;
        let mut rng = stream(7, n, 0);
        let x: Vec<f64> = (0..3 * n).map(|_| rng.gen_range(-0.9..0.9)).collect();
        let mut en = Energy::new(n);
        en.set_radius(0.2, &x);
        let mut g = vec![0.0; 3 * n];
        en.eval(&x, &mut g);
        let mut gtmp = vec![0.0; 3 * n];
        for k in [0, 5, 77, 179] {
            let h = 1e-6;
            let mut xp = x.clone();
            xp[k] += h;
            let ep = en.eval(&xp, &mut gtmp);
            xp[k] -= 2.0 * h;
            let em = en.eval(&xp, &mut gtmp);
            let fd = (ep - em) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-5 * (1.0 + g[k].abs()),
                "k={k} fd={fd} g={}",
                g[k]
            );
        }
    }

    #[test]
    fn zero_is_an_error_and_one_is_exact() {
        assert_eq!(
            pack(0, &PackOptions::default()),
            Err(PackingError::ZeroSpheres)
        );
        let p = pack(1, &PackOptions::default()).unwrap();
        assert_eq!(p.radius, 1.0);
        assert!(p.verify().is_ok());
    }

    #[test]
    fn deterministic_given_seed() {
        let o = PackOptions {
            starts: 2,
            hops: 2,
            seed: 3,
            ..PackOptions::default()
        };
        assert_eq!(pack(9, &o).unwrap(), pack(9, &o).unwrap());
    }

    #[test]
    fn certify_rescales_and_verifies() {
        // Scaling only (no translation): centres 0 and 2/3, radius 1/3.
        let p = certify(&[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]).unwrap();
        assert!(p.verify().is_ok());
        assert!((p.radius - 1.0 / 3.0).abs() < 1e-12);
        let p = certify(&[[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).unwrap();
        assert!((p.radius - 0.5).abs() < 1e-12);
        assert!(certify(&[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]).is_none());
    }
}

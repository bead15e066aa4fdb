//! Neighbour search: a cell list rebuilt every step and the list of unordered pairs within the
//! kernel support, each pair stored once with its kernel value and gradient factor.
//!
//! Determinism: particles are binned by a stable counting sort, pairs are generated per particle
//! in a fixed scan order (cells row by row, particles by index) in fixed-size chunks, and every
//! per-particle sum visits its pairs in stored order — so the results are bit-identical for any
//! number of threads.
//!
//! Pair (i, j) with i < j stores W(r, h_ij) and ∇_i W = F (r_i − r_j), for the symmetrised
//! smoothing length h_ij = (h_i + h_j)/2 (momentum-conserving: ∇_j W = −∇_i W); with
//! anisotropic kernels ([`crate::sph::shape`]), W and ∇_i W of the symmetrised tensor
//! H_ij = (H_i + H_j)/2. The pairs are kept as a structure of arrays (indices, W, ∇W), sorted by i, so a pass reads
//! only the columns it needs and the kernel values can be rewritten while the indices are
//! shared ([`crate::sph::sweep`]).

use rayon::prelude::*;

use super::kernel::Kernel;
use super::shape;

/// Particles binned into square cells.
#[derive(Clone, Debug)]
pub struct CellList {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    /// `start[c]..start[c + 1]` indexes `items` for cell c (row-major, c = cy·nx + cx).
    start: Vec<u32>,
    /// Particle indices, ascending within a cell.
    items: Vec<u32>,
}

impl CellList {
    /// Bins the points (x, y) into cells at least `min_cell` wide (wider if the points are very
    /// spread out, so the grid stays O(N) in size).
    pub fn build(x: &[f64], y: &[f64], min_cell: f64) -> CellList {
        let n = x.len();
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for k in 0..n {
            xmin = xmin.min(x[k]);
            xmax = xmax.max(x[k]);
            ymin = ymin.min(y[k]);
            ymax = ymax.max(y[k]);
        }
        if n == 0 {
            (xmin, xmax, ymin, ymax) = (0.0, 0.0, 0.0, 0.0);
        }
        let budget = (4 * n + 1024) as f64;
        let mut cell = min_cell.max(f64::MIN_POSITIVE);
        let cells_for =
            |c: f64| ((xmax - xmin) / c + 1.0).floor() * ((ymax - ymin) / c + 1.0).floor();
        if cells_for(cell) > budget {
            cell = ((xmax - xmin) * (ymax - ymin) / budget).sqrt().max(cell);
            while cells_for(cell) > budget {
                cell *= 1.5;
            }
        }
        let nx = ((xmax - xmin) / cell).floor() as usize + 1;
        let ny = ((ymax - ymin) / cell).floor() as usize + 1;
        let mut start = vec![0u32; nx * ny + 1];
        let cell_of: Vec<u32> = (0..n)
            .map(|k| {
                let cx = (((x[k] - xmin) / cell) as usize).min(nx - 1);
                let cy = (((y[k] - ymin) / cell) as usize).min(ny - 1);
                (cy * nx + cx) as u32
            })
            .collect();
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..nx * ny {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; n];
        for (k, &c) in cell_of.iter().enumerate() {
            items[fill[c as usize] as usize] = k as u32;
            fill[c as usize] += 1;
        }
        CellList {
            x0: xmin,
            y0: ymin,
            cell,
            nx,
            ny,
            start,
            items,
        }
    }

    /// Calls `f(k)` for every particle in the 3×3 block of cells around (px, py), in a fixed
    /// order (rows south to north, then by index). Points farther than one cell from the binned
    /// area see nothing.
    #[inline]
    pub fn for_each_near(&self, px: f64, py: f64, mut f: impl FnMut(usize)) {
        let fx = ((px - self.x0) / self.cell).floor();
        let fy = ((py - self.y0) / self.cell).floor();
        if !(fx >= -1.0 && fy >= -1.0 && fx <= self.nx as f64 && fy <= self.ny as f64) {
            return;
        }
        let (cx, cy) = (fx as i64, fy as i64);
        for yy in (cy - 1).max(0)..=(cy + 1).min(self.ny as i64 - 1) {
            let row = yy as usize * self.nx;
            let x_lo = (cx - 1).max(0) as usize;
            let x_hi = (cx + 1).min(self.nx as i64 - 1);
            if x_hi < x_lo as i64 {
                continue;
            }
            let (a, b) = (
                self.start[row + x_lo] as usize,
                self.start[row + x_hi as usize + 1] as usize,
            );
            for &k in &self.items[a..b] {
                f(k as usize);
            }
        }
    }

    /// Cell width, m.
    pub fn cell(&self) -> f64 {
        self.cell
    }
}

/// One unordered pair within the kernel support, as [`PairList::sum_of`] hands it out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// W(|r_i − r_j|, h_ij), 1/m².
    pub w: f64,
    /// ∇_i W, 1/m³ (∇_j W = −∇_i W exactly).
    pub g: [f64; 2],
}

impl Pair {
    /// ∇_k W for particle `k` of the pair (the lower one: `g`; the higher: −`g`).
    #[inline]
    pub fn gradient_at(&self, k: usize) -> [f64; 2] {
        if k == self.i as usize {
            self.g
        } else {
            [-self.g[0], -self.g[1]]
        }
    }
}

/// The pairs of a particle set, with per-particle indices into them.
///
/// Built with a *skin* (a Verlet list): the stored pairs are every pair closer than
/// support·h_ij + skin when the list was built; the density sweep re-evaluates them at the
/// current positions (pairs now beyond the support get W = F = 0), and
/// [`PairList::is_stale`] says when particles have moved or smoothing lengths grown enough
/// that a pair outside the list could have come within the support, so the list must be rebuilt.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    /// Lower particle of each pair; the pairs are sorted by it.
    pub i: Vec<u32>,
    /// Higher particle of each pair (within one lower particle, in the cell-scan order of
    /// the build).
    pub j: Vec<u32>,
    /// Kernel value of each pair, 1/m² (see [`Pair::w`]).
    pub w: Vec<f64>,
    /// ∂W/∂x_i of each pair, 1/m³ (see [`Pair::g`]).
    pub gx: Vec<f64>,
    /// ∂W/∂y_i of each pair, 1/m³.
    pub gy: Vec<f64>,
    /// `own[k]..own[k + 1]`: the pairs whose `i` is k.
    own: Vec<u32>,
    /// `rev_start[k]..rev_start[k + 1]` indexes `rev`: the pairs whose `j` is k, ascending.
    rev_start: Vec<u32>,
    rev: Vec<u32>,
    /// Positions and smoothing lengths when the list was built.
    built: Vec<[f64; 3]>,
    skin: f64,
    /// Pairs within the support at the last evaluation.
    inside: usize,
}

/// The per-particle indices of pairs `(i, j)` (sorted by `i`, i < j < n): `own` (the pairs of
/// each lower particle), `rev_start` and `rev` (the pairs of each higher particle, ascending).
fn indices(pi: &[u32], pj: &[u32], n: usize) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let mut own = vec![0u32; n + 1];
    let mut rev_start = vec![0u32; n + 1];
    for (&i, &j) in pi.iter().zip(pj) {
        own[i as usize + 1] += 1;
        rev_start[j as usize + 1] += 1;
    }
    for k in 0..n {
        own[k + 1] += own[k];
        rev_start[k + 1] += rev_start[k];
    }
    let mut fill = rev_start.clone();
    let mut rev = vec![0u32; pj.len()];
    for (q, &j) in pj.iter().enumerate() {
        let at = &mut fill[j as usize];
        rev[*at as usize] = q as u32;
        *at += 1;
    }
    (own, rev_start, rev)
}

/// What a [`PairList`] is, as data (for checkpoints): its pairs in order with their kernel
/// values, the positions and smoothing lengths it was built at, and its skin. The per-particle
/// indices are rebuilt from the pairs ([`PairList::from_state`]).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct PairState {
    /// Lower particle of each pair.
    pub i: Vec<u32>,
    /// Higher particle of each pair.
    pub j: Vec<u32>,
    /// Kernel value of each pair.
    pub w: Vec<f64>,
    /// ∂W/∂x_i of each pair.
    pub gx: Vec<f64>,
    /// ∂W/∂y_i of each pair.
    pub gy: Vec<f64>,
    /// Positions and smoothing lengths at the build.
    pub built: Vec<[f64; 3]>,
    /// Skin, m.
    pub skin: f64,
    /// Pairs within the support at the last evaluation.
    pub inside: usize,
}

impl PairList {
    /// The list as data.
    pub fn to_state(&self) -> PairState {
        PairState {
            i: self.i.clone(),
            j: self.j.clone(),
            w: self.w.clone(),
            gx: self.gx.clone(),
            gy: self.gy.clone(),
            built: self.built.clone(),
            skin: self.skin,
            inside: self.inside,
        }
    }

    /// The list of `s` for `n` particles, its indices rebuilt as a build makes them. Refuses,
    /// with what is wrong, a state that is not one a build could have made: arrays of unequal
    /// lengths, a build for another particle count, pairs not sorted by their lower particle
    /// or not lower < higher < n, a skin or a value that is not finite.
    pub fn from_state(s: PairState, n: usize) -> Result<PairList, String> {
        let m = s.i.len();
        if s.j.len() != m || s.w.len() != m || s.gx.len() != m || s.gy.len() != m {
            return Err(format!(
                "the pair arrays have {m}, {}, {}, {} and {} entries",
                s.j.len(),
                s.w.len(),
                s.gx.len(),
                s.gy.len()
            ));
        }
        if m == 0 && s.built.is_empty() {
            return Ok(PairList::default());
        }
        if s.built.len() != n {
            return Err(format!(
                "the pairs were built for {} particles, the state has {n}",
                s.built.len()
            ));
        }
        if u32::try_from(m).is_err() || u32::try_from(n).is_err() || s.inside > m {
            return Err(format!("{m} pairs, {} inside, for {n} particles", s.inside));
        }
        for q in 0..m {
            let (i, j) = (s.i[q] as usize, s.j[q] as usize);
            if !(i < j && j < n) || (q > 0 && s.i[q - 1] > s.i[q]) {
                return Err(format!("pair {q} ({i}, {j}) is out of order or range"));
            }
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(s.skin.is_finite()
            && s.skin >= 0.0
            && finite(&s.w)
            && finite(&s.gx)
            && finite(&s.gy)
            && s.built.iter().all(|b| finite(b)))
        {
            return Err("a kernel value, position or the skin is not finite".into());
        }
        let (own, rev_start, rev) = indices(&s.i, &s.j, n);
        Ok(PairList {
            i: s.i,
            j: s.j,
            w: s.w,
            gx: s.gx,
            gy: s.gy,
            own,
            rev_start,
            rev,
            built: s.built,
            skin: s.skin,
            inside: s.inside,
        })
    }
}

/// Bounding box of displacements (min x, max x, min y, max y) and the largest growth of a
/// smoothing length since a pair list was built.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Drift(pub [f64; 5]);

impl Drift {
    /// The identity of [`Drift::merge`].
    pub const NONE: Drift = Drift([
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
    ]);

    /// Combines two drifts (exact: minima and maxima; NaN propagates).
    #[inline]
    pub fn merge(a: Drift, b: Drift) -> Drift {
        let (a, b) = (a.0, b.0);
        let nan = a.iter().chain(&b).any(|v| v.is_nan());
        if nan {
            return Drift([f64::NAN; 5]);
        }
        Drift([
            a[0].min(b[0]),
            a[1].max(b[1]),
            a[2].min(b[2]),
            a[3].max(b[3]),
            a[4].max(b[4]),
        ])
    }
}

/// A pair found by a build: (i, j, W, ∂W/∂x_i, ∂W/∂y_i).
type Found = (u32, u32, f64, f64, f64);

/// Particles per parallel work item (fixed, so the work split does not depend on threads).
const CHUNK: usize = 512;

/// Re-evaluates the pairs (`i`, `j`) into (`w`, `gx`, `gy`) at the positions and smoothing lengths
/// given; returns how many are within the support. One straight loop over the pair columns,
/// so that it vectorises (the indices are clamped into range, which every stored index already
/// is, so the loop carries no bounds check; the kernel is branch-free).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // the pair columns and the particle columns
fn refresh_span<K: Kernel + ?Sized>(
    i: &[u32],
    j: &[u32],
    w: &mut [f64],
    gx: &mut [f64],
    gy: &mut [f64],
    x: &[f64],
    y: &[f64],
    sml: &[f64],
    kernel: &K,
) -> usize {
    let n = x.len().min(y.len()).min(sml.len());
    let Some(last) = n.checked_sub(1) else {
        return 0;
    };
    let (x, y, sml) = (&x[..n], &y[..n], &sml[..n]);
    let support = kernel.support();
    let mut inside = 0usize;
    for ((((&a, &b), wq), gxq), gyq) in i
        .iter()
        .zip(j)
        .zip(w.iter_mut())
        .zip(gx.iter_mut())
        .zip(gy.iter_mut())
    {
        let (a, b) = ((a as usize).min(last), (b as usize).min(last));
        let (dx, dy) = (x[a] - x[b], y[a] - y[b]);
        let r2 = dx * dx + dy * dy;
        let h = 0.5 * (sml[a] + sml[b]);
        let (wv, fv) = kernel.value_and_factor(r2, h);
        let reach = support * h;
        let within = r2 < reach * reach;
        *wq = if within { wv } else { 0.0 };
        *gxq = if within { fv * dx } else { 0.0 };
        *gyq = if within { fv * dy } else { 0.0 };
        // Wrapping: an overflow check would stop the loop from vectorising (the count is
        // at most the number of pairs).
        inside = inside.wrapping_add(usize::from(within));
    }
    inside
}

/// [`refresh_span`] compiled with more vector instructions enabled: the same IEEE operations
/// in the same order as the baseline build — Rust never fuses a multiply and an add on its
/// own — so the same bits.
macro_rules! refresh_span_with {
    ($name:ident, $features:literal, $doc:literal) => {
        #[doc = $doc]
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        #[allow(clippy::too_many_arguments)]
        fn $name<K: Kernel + ?Sized>(
            i: &[u32],
            j: &[u32],
            w: &mut [f64],
            gx: &mut [f64],
            gy: &mut [f64],
            x: &[f64],
            y: &[f64],
            sml: &[f64],
            kernel: &K,
        ) -> usize {
            refresh_span(i, j, w, gx, gy, x, y, sml, kernel)
        }
    };
}

refresh_span_with!(
    refresh_span_avx512,
    "avx512f,avx512vl,avx512dq",
    "[`refresh_span`] for AVX-512 (8 pairs per instruction); the same bits."
);
refresh_span_with!(
    refresh_span_avx2,
    "avx2",
    "[`refresh_span`] for AVX2 (4 pairs per instruction); the same bits."
);

/// The widest vector instructions this processor has, for the pair refresh (ordered from
/// narrowest to widest).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// Baseline x86-64 (SSE2) or another architecture.
    Baseline,
    /// AVX2.
    Avx2,
    /// AVX-512 (F, VL, DQ).
    Avx512,
}

impl Simd {
    /// What this processor supports (asked once per call; the answer is cached by std).
    pub fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx512dq")
            {
                return Simd::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Simd::Avx2;
            }
        }
        Simd::Baseline
    }
}

/// Kernel value and factor within the support, zero beyond (a pair held in the skin).
#[inline(always)]
pub fn evaluate<K: Kernel + ?Sized>(kernel: &K, r2: f64, h: f64) -> (f64, f64) {
    let reach = kernel.support() * h;
    if r2 < reach * reach {
        kernel.value_and_factor(r2, h)
    } else {
        (0.0, 0.0)
    }
}

impl PairList {
    /// Finds every pair closer than support·h_ij and evaluates the kernel once per pair.
    pub fn build<K: Kernel + ?Sized>(x: &[f64], y: &[f64], sml: &[f64], kernel: &K) -> PairList {
        PairList::build_with_skin(x, y, sml, kernel, 0.0)
    }

    /// Finds every pair closer than support·h_ij + `skin` (m) and evaluates the kernel once
    /// per pair (zero beyond the support).
    pub fn build_with_skin<K: Kernel + ?Sized>(
        x: &[f64],
        y: &[f64],
        sml: &[f64],
        kernel: &K,
        skin: f64,
    ) -> PairList {
        PairList::build_inner(x, y, sml, None, kernel, skin)
    }

    /// [`PairList::build_with_skin`] with anisotropic kernels of shapes `shape`
    /// ([`crate::sph::shape`]): the pairs within support·(ℓ_i + ℓ_j)/2 + `skin`, ℓ = h times
    /// the longer axis of S (which bounds the pair tensor's longer axis), each evaluated with
    /// H_ij. The list records ℓ as the smoothing length it was built at, so
    /// [`PairList::is_stale`] must be given ℓ ([`shape::reach_length`]).
    pub fn build_shaped<K: Kernel + ?Sized>(
        x: &[f64],
        y: &[f64],
        sml: &[f64],
        shape: &[[f64; 3]],
        kernel: &K,
        skin: f64,
    ) -> PairList {
        PairList::build_inner(x, y, sml, Some(shape), kernel, skin)
    }

    fn build_inner<K: Kernel + ?Sized>(
        x: &[f64],
        y: &[f64],
        sml: &[f64],
        shape: Option<&[[f64; 3]]>,
        kernel: &K,
        skin: f64,
    ) -> PairList {
        let n = x.len();
        let support = kernel.support();
        let len: Vec<f64> = match shape {
            Some(s) => (0..n).map(|k| shape::reach_length(sml[k], s[k])).collect(),
            None => sml.to_vec(),
        };
        let h_max = len.iter().copied().fold(0.0, f64::max);
        let cells = CellList::build(x, y, support * h_max + skin);
        let chunks: Vec<Vec<Found>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::with_capacity(CHUNK * 16);
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let (xi, yi, hi) = (x[i], y[i], len[i]);
                    cells.for_each_near(xi, yi, |j| {
                        if j <= i {
                            return;
                        }
                        let (dx, dy) = (xi - x[j], yi - y[j]);
                        let r2 = dx * dx + dy * dy;
                        let h = 0.5 * (hi + len[j]);
                        let reach = support * h + skin;
                        if r2 < reach * reach {
                            let (w, g) = match shape {
                                Some(s) => {
                                    let hm = shape::pair_tensor(sml[i], s[i], sml[j], s[j]);
                                    shape::value_and_gradient(kernel, dx, dy, hm)
                                }
                                None => {
                                    let (w, f) = evaluate(kernel, r2, h);
                                    (w, [f * dx, f * dy])
                                }
                            };
                            out.push((i as u32, j as u32, w, g[0], g[1]));
                        }
                    });
                }
                out
            })
            .collect();
        let total: usize = chunks.iter().map(Vec::len).sum();
        let (mut pi, mut pj) = (Vec::with_capacity(total), Vec::with_capacity(total));
        let mut pw = Vec::with_capacity(total);
        let (mut gx, mut gy) = (Vec::with_capacity(total), Vec::with_capacity(total));
        for (i, j, w, a, b) in chunks.into_iter().flatten() {
            pi.push(i);
            pj.push(j);
            pw.push(w);
            gx.push(a);
            gy.push(b);
        }
        let (own, rev_start, rev) = indices(&pi, &pj, n);
        let inside = pw.iter().filter(|&&w| w > 0.0).count();
        PairList {
            i: pi,
            j: pj,
            w: pw,
            gx,
            gy,
            own,
            rev_start,
            rev,
            built: (0..n).map(|k| [x[k], y[k], len[k]]).collect(),
            skin,
            inside,
        }
    }

    /// True if the list can no longer be trusted: the particle count changed, or
    /// 2·(largest displacement since the build) + support·(largest growth of a smoothing length)
    /// reaches the skin — then a pair that was beyond support·h_ij + skin may now be within the
    /// support.
    pub fn is_stale(&self, x: &[f64], y: &[f64], sml: &[f64], support: f64) -> bool {
        if x.len() != self.built.len() {
            return true;
        }
        let e = (0..x.len())
            .into_par_iter()
            .with_min_len(4096)
            .map(|k| self.drift_of(k, x[k], y[k], sml[k]))
            .reduce(|| Drift::NONE, Drift::merge);
        self.is_stale_after(&e, support)
    }

    /// One particle's displacement and smoothing-length growth since the build, to be merged
    /// with [`Drift::merge`] and judged by [`PairList::is_stale_after`] (lets a pass that already
    /// visits every particle decide staleness on the way). Indices beyond the build give a drift
    /// that makes the list stale.
    #[inline]
    pub fn drift_of(&self, k: usize, x: f64, y: f64, sml: f64) -> Drift {
        match self.built.get(k) {
            Some(b) => {
                let (dx, dy) = (x - b[0], y - b[1]);
                Drift([dx, dx, dy, dy, sml - b[2]])
            }
            None => Drift([f64::NAN; 5]),
        }
    }

    /// The decision of [`PairList::is_stale`] from the merged drift of every particle.
    ///
    /// Distances change only by relative displacements, so displacements are measured from the
    /// centre c of their bounding box: |Δ_i − Δ_j| ≤ |Δ_i − c| + |Δ_j − c| ≤ twice the box's
    /// half-diagonal. Minima and maxima are exact whatever the reduction order, so the decision
    /// is the same on any thread count.
    pub fn is_stale_after(&self, e: &Drift, support: f64) -> bool {
        let e = &e.0;
        let (hx, hy) = (0.5 * (e[1] - e[0]), 0.5 * (e[3] - e[2]));
        let (d2, dh) = (hx * hx + hy * hy, e[4]);
        // NaN positions make the list stale (and are caught at the chokepoint).
        let reach = 2.0 * d2.sqrt() + support * dh;
        reach.is_nan() || reach >= self.skin
    }

    /// Particles the list was built for.
    pub fn built_for(&self) -> usize {
        self.built.len()
    }

    /// Re-evaluates every stored pair at the current positions and smoothing lengths (pairs
    /// now beyond the support get W = F = 0), with the widest vector instructions the
    /// processor has.
    pub fn refresh<K: Kernel + ?Sized>(&mut self, x: &[f64], y: &[f64], sml: &[f64], kernel: &K) {
        self.refresh_with(Simd::detect(), x, y, sml, kernel);
    }

    /// [`PairList::refresh`] with the instruction set given: every choice gives the same bits
    /// (tested); `simd` beyond what the processor supports falls back to the baseline.
    pub fn refresh_with<K: Kernel + ?Sized>(
        &mut self,
        simd: Simd,
        x: &[f64],
        y: &[f64],
        sml: &[f64],
        kernel: &K,
    ) {
        let simd = simd.min(Simd::detect());
        self.refresh_by(|i, j, w, gx, gy| match simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is AVX-512 only if the processor supports it (checked above).
            Simd::Avx512 => unsafe { refresh_span_avx512(i, j, w, gx, gy, x, y, sml, kernel) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd` is AVX2 only if the processor supports it (checked above).
            Simd::Avx2 => unsafe { refresh_span_avx2(i, j, w, gx, gy, x, y, sml, kernel) },
            _ => refresh_span(i, j, w, gx, gy, x, y, sml, kernel),
        });
    }

    /// Re-evaluates the pairs in pieces, one per sweep range (each thread then tends to refresh
    /// the pairs it sums): `span(i, j, w, gx, gy)` fills one piece's columns and returns how
    /// many of its pairs are within the support.
    fn refresh_by(
        &mut self,
        span: impl Fn(&[u32], &[u32], &mut [f64], &mut [f64], &mut [f64]) -> usize + Sync,
    ) {
        let ranges = super::sweep::ranges(self.built.len());
        let spans: Vec<_> = ranges.iter().map(|r| self.own_span(r.clone())).collect();
        let pieces: Vec<_> = spans
            .iter()
            .map(|s| (&self.i[s.clone()], &self.j[s.clone()]))
            .zip(super::sweep::split(&mut self.w, &spans))
            .zip(super::sweep::split(&mut self.gx, &spans))
            .zip(super::sweep::split(&mut self.gy, &spans))
            .collect();
        self.inside =
            super::sweep::sum_pieces(pieces, |((((i, j), w), gx), gy)| span(i, j, w, gx, gy));
    }

    /// [`PairList::refresh`] with anisotropic kernels: each pair evaluated with the tensor
    /// H_ij = (sml_i S_i + sml_j S_j)/2 ([`crate::sph::shape`]).
    pub fn refresh_shaped<K: Kernel + ?Sized>(
        &mut self,
        x: &[f64],
        y: &[f64],
        sml: &[f64],
        shape: &[[f64; 3]],
        kernel: &K,
    ) {
        self.refresh_by(|i, j, w, gx, gy| {
            let mut inside = 0;
            for q in 0..i.len() {
                let (a, b) = (i[q] as usize, j[q] as usize);
                let hm = shape::pair_tensor(sml[a], shape[a], sml[b], shape[b]);
                let (wv, g) = shape::value_and_gradient(kernel, x[a] - x[b], y[a] - y[b], hm);
                (w[q], gx[q], gy[q]) = (wv, g[0], g[1]);
                inside += usize::from(wv > 0.0);
            }
            inside
        });
    }

    /// Pairs within the support at the last evaluation.
    pub fn inside(&self) -> usize {
        self.inside
    }

    /// Number of stored unordered pairs (within the support or the skin).
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// True when no two particles interact.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// The pairs whose lower particle is `k` (the partner is each pair's `j`), as indices.
    #[inline]
    pub fn own(&self, k: usize) -> std::ops::Range<usize> {
        self.own[k] as usize..self.own[k + 1] as usize
    }

    /// The pairs whose lower particle lies in `particles` (contiguous: the pairs are sorted by
    /// it), as indices.
    #[inline]
    pub fn own_span(&self, particles: std::ops::Range<usize>) -> std::ops::Range<usize> {
        self.own[particles.start] as usize..self.own[particles.end] as usize
    }

    /// The pairs whose higher particle is `k`, ascending (the partner is each pair's `i`), as
    /// indices.
    #[inline]
    pub fn others(&self, k: usize) -> &[u32] {
        &self.rev[self.rev_start[k] as usize..self.rev_start[k + 1] as usize]
    }

    /// Pair `q`.
    #[inline]
    pub fn get(&self, q: usize) -> Pair {
        Pair {
            i: self.i[q],
            j: self.j[q],
            w: self.w[q],
            g: [self.gx[q], self.gy[q]],
        }
    }

    /// Σ over the pairs of `k` of `term(pair, partner)`, own pairs first then the others, each
    /// in stored order (so the sum's bits do not depend on threads). For tests and one-off
    /// sums; the step's passes are sweeps ([`crate::sph::sweep`]).
    pub fn sum_of<const N: usize>(
        &self,
        k: usize,
        term: impl Fn(&Pair, usize) -> [f64; N],
    ) -> [f64; N] {
        let mut a = [0.0; N];
        let own = self.own(k).map(|q| (q, self.j[q]));
        let others = self
            .others(k)
            .iter()
            .map(|&q| (q as usize, self.i[q as usize]));
        for (q, partner) in own.chain(others) {
            let t = term(&self.get(q), partner as usize);
            for c in 0..N {
                a[c] += t[c];
            }
        }
        a
    }
}

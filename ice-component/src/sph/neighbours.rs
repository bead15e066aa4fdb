//! Neighbour search: a cell list rebuilt every step and the list of unordered pairs within the
//! kernel support, each pair stored once with its kernel value and gradient factor.
//!
//! Determinism: particles are binned by a stable counting sort, pairs are generated per particle
//! in a fixed scan order (cells row by row, particles by index) in fixed-size chunks, and every
//! per-particle sum visits its pairs in stored order — so the results are bit-identical for any
//! number of threads.
//!
//! Pair (i, j) with i < j stores W(r, h_ij) and F with ∇_i W = F (r_i − r_j), for the
//! symmetrised smoothing length h_ij = (h_i + h_j)/2 (momentum-conserving: ∇_j W = −∇_i W).

use rayon::prelude::*;

use super::kernel::Kernel;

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

/// One unordered pair within the kernel support.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// W(|r_i − r_j|, h_ij), 1/m².
    pub w: f64,
    /// F with ∇_k W = F (r_k − r_other) for either particle k of the pair, 1/m⁴ (the
    /// separation is recomputed from the positions where it is needed: 24-byte pairs stream
    /// faster than 40-byte ones, and a − b = −(b − a) exactly keeps the two sides antisymmetric).
    pub f: f64,
}

/// The pairs of a particle set, with per-particle indices into them.
///
/// Built with a *skin* (a Verlet list): the stored pairs are every pair closer than
/// support·h_ij + skin when the list was built; [`PairList::refresh`] re-evaluates them at the
/// current positions (pairs now beyond the support get W = F = 0), and
/// [`PairList::is_stale`] says when particles have moved or smoothing lengths grown enough
/// that a pair outside the list could have come within the support, so the list must be rebuilt.
#[derive(Clone, Debug, Default)]
pub struct PairList {
    /// Pairs sorted by `i`.
    pub pairs: Vec<Pair>,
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

/// Bounding box of displacements (min x, max x, min y, max y) and the largest growth of a
/// smoothing length since a pair list was built.
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// Particles per parallel work item (fixed, so the work split does not depend on threads).
const CHUNK: usize = 512;

/// Re-evaluates a run of pairs; returns how many are within the support. Kept out of line so
/// profiles show the neighbour refresh by name.
#[inline(never)]
fn refresh_chunk<K: Kernel + ?Sized>(
    chunk: &mut [Pair],
    x: &[f64],
    y: &[f64],
    sml: &[f64],
    kernel: &K,
) -> usize {
    let mut inside = 0;
    for p in chunk {
        let (i, j) = (p.i as usize, p.j as usize);
        let (dx, dy) = (x[i] - x[j], y[i] - y[j]);
        (p.w, p.f) = evaluate(kernel, dx * dx + dy * dy, 0.5 * (sml[i] + sml[j]));
        inside += usize::from(p.w > 0.0);
    }
    inside
}

/// Kernel value and factor within the support, zero beyond (a pair held in the skin).
#[inline]
fn evaluate<K: Kernel + ?Sized>(kernel: &K, r2: f64, h: f64) -> (f64, f64) {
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
        let n = x.len();
        let support = kernel.support();
        let h_max = sml.iter().copied().fold(0.0, f64::max);
        let cells = CellList::build(x, y, support * h_max + skin);
        let chunks: Vec<Vec<Pair>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::with_capacity(CHUNK * 16);
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let (xi, yi, hi) = (x[i], y[i], sml[i]);
                    cells.for_each_near(xi, yi, |j| {
                        if j <= i {
                            return;
                        }
                        let (dx, dy) = (xi - x[j], yi - y[j]);
                        let r2 = dx * dx + dy * dy;
                        let h = 0.5 * (hi + sml[j]);
                        let reach = support * h + skin;
                        if r2 < reach * reach {
                            let (w, f) = evaluate(kernel, r2, h);
                            out.push(Pair {
                                i: i as u32,
                                j: j as u32,
                                w,
                                f,
                            });
                        }
                    });
                }
                out
            })
            .collect();
        let total: usize = chunks.iter().map(Vec::len).sum();
        let mut pairs = Vec::with_capacity(total);
        for c in chunks {
            pairs.extend_from_slice(&c);
        }
        let mut own = vec![0u32; n + 1];
        let mut rev_start = vec![0u32; n + 1];
        for p in &pairs {
            own[p.i as usize + 1] += 1;
            rev_start[p.j as usize + 1] += 1;
        }
        for k in 0..n {
            own[k + 1] += own[k];
            rev_start[k + 1] += rev_start[k];
        }
        let mut fill = rev_start.clone();
        let mut rev = vec![0u32; pairs.len()];
        for (q, p) in pairs.iter().enumerate() {
            let s = &mut fill[p.j as usize];
            rev[*s as usize] = q as u32;
            *s += 1;
        }
        let inside = pairs.iter().filter(|p| p.w > 0.0).count();
        PairList {
            pairs,
            own,
            rev_start,
            rev,
            built: (0..n).map(|k| [x[k], y[k], sml[k]]).collect(),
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

    /// Re-evaluates every stored pair at the current positions and smoothing lengths.
    pub fn refresh<K: Kernel + ?Sized>(&mut self, x: &[f64], y: &[f64], sml: &[f64], kernel: &K) {
        self.inside = self
            .pairs
            .par_chunks_mut(4096)
            .map(|chunk| refresh_chunk(chunk, x, y, sml, kernel))
            .sum();
    }

    /// Pairs within the support at the last evaluation.
    pub fn inside(&self) -> usize {
        self.inside
    }

    /// Number of stored unordered pairs (within the support or the skin).
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when no two particles interact.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The pairs whose lower particle is `k` (the partner is each pair's `j`).
    #[inline]
    pub fn own(&self, k: usize) -> &[Pair] {
        &self.pairs[self.own[k] as usize..self.own[k + 1] as usize]
    }

    /// The pairs whose higher particle is `k`, ascending (the partner is each pair's `i`).
    #[inline]
    pub fn others(&self, k: usize) -> impl Iterator<Item = &Pair> {
        self.rev[self.rev_start[k] as usize..self.rev_start[k + 1] as usize]
            .iter()
            .map(|&q| &self.pairs[q as usize])
    }

    /// Σ over the pairs of `k` of `term(pair, partner)`, own pairs first then the others, each
    /// in stored order (so the sum's bits do not depend on threads). `term` returns values, so
    /// the accumulators stay in registers.
    #[inline]
    pub fn sum_of<const N: usize>(
        &self,
        k: usize,
        term: impl Fn(&Pair, usize) -> [f64; N],
    ) -> [f64; N] {
        let mut a = [0.0; N];
        for p in self.own(k) {
            let t = term(p, p.j as usize);
            for c in 0..N {
                a[c] += t[c];
            }
        }
        for p in self.others(k) {
            let t = term(p, p.i as usize);
            for c in 0..N {
                a[c] += t[c];
            }
        }
        a
    }
}

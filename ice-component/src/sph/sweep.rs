//! Deterministic parallel sweeps over the pair list: each pair's interaction computed once and
//! given to both of its particles, in an order that does not depend on the number of threads.
//!
//! The particles are split into contiguous ranges, one work item each. A range sweeps its own
//! pairs (those whose lower particle i lies in it) in stored order — ascending pair index q —
//! adding the pair's two terms to i and, if j lies in the range too, to j. A pair whose j lies
//! in a later range is given to j by that range instead: before its sweep, a range computes for
//! each of its particles the terms of the pairs coming from earlier ranges (the first entries
//! of [`PairList::others`], ascending q). Both compute the term with the same function of the
//! same inputs, so both get the same bits.
//!
//! Every particle therefore receives its terms in ascending q whatever the split: those from
//! earlier ranges first (their q are smaller), then those of its own range as the sweep meets
//! them — the pairs (i′, k) with i′ < k before its own pairs (k, j). Its sum is complete once
//! the sweep has passed its own pairs, so the per-particle work that needs the sum (the stress
//! update after the velocity gradient, say) runs there, in the same pass.
//!
//! Compared with gathering both sides per particle, each interaction is computed once (plus
//! once more for the few pairs that cross a range boundary) and the pairs are read in order.

use std::ops::Range;

use super::neighbours::PairList;

/// Smallest range worth a work item of its own when there are more particles than threads
/// (a range boundary costs a second evaluation of the pairs that cross it).
const MIN_RANGE: usize = 8192;

/// The particle ranges of a sweep over `n` particles on the current rayon pool: one per thread,
/// two per thread when the ranges stay above `MIN_RANGE` (8 192) (so a thread slowed by another
/// tenant of the machine can hand work over). The results do not depend on this split.
pub fn ranges(n: usize) -> Vec<Range<usize>> {
    let threads = rayon::current_num_threads().max(1);
    let parts = if n >= 2 * threads * MIN_RANGE {
        2 * threads
    } else {
        threads
    }
    .min(n.max(1));
    (0..parts)
        .map(|t| t * n / parts..(t + 1) * n / parts)
        .collect()
}

/// `v` cut into the pieces of `ranges` (contiguous and ascending, covering `v`).
pub fn split<'a, T>(v: &'a mut [T], ranges: &[Range<usize>]) -> Vec<&'a mut [T]> {
    let mut rest = v;
    let mut out = Vec::with_capacity(ranges.len());
    let mut at = 0;
    for r in ranges {
        let (piece, tail) = std::mem::take(&mut rest).split_at_mut(r.end - at);
        out.push(piece);
        rest = tail;
        at = r.end;
    }
    out
}

/// Sweeps the pairs of the particles `r` (see the module documentation).
///
/// - `cross(q, k)`: the term particle k of `r` receives from pair q, whose lower particle lies
///   before `r` — the same value `pair(q).1` gives;
/// - `pair(q)`: the terms (for i, for j) of pair q, whose lower particle i lies in `r`;
/// - `finish(o, k, sum)`: called for every particle k = `r.start + o` of `r` in order, with its
///   complete sum.
///
/// `acc` is scratch for the partial sums of `r`'s particles (`r.len()` entries).
#[inline]
pub fn sweep<const N: usize>(
    pairs: &PairList,
    r: Range<usize>,
    acc: &mut [[f64; N]],
    mut cross: impl FnMut(usize, usize) -> [f64; N],
    mut pair: impl FnMut(usize) -> ([f64; N], [f64; N]),
    mut finish: impl FnMut(usize, usize, [f64; N]),
) {
    let lo = r.start;
    for (k, a) in r.clone().zip(acc.iter_mut()) {
        let mut s = [0.0; N];
        for &q in pairs.others(k) {
            let q = q as usize;
            if pairs.i[q] as usize >= lo {
                break;
            }
            let t = cross(q, k);
            for c in 0..N {
                s[c] += t[c];
            }
        }
        *a = s;
    }
    for (o, k) in r.enumerate() {
        let mut s = acc[o];
        for q in pairs.own(k) {
            let (ti, tj) = pair(q);
            for c in 0..N {
                s[c] += ti[c];
            }
            // j > k ≥ lo, so j − lo does not wrap, and it indexes `acc` exactly when j lies
            // in `r` (wrapping: an overflow check here would cost a branch per pair).
            if let Some(a) = acc.get_mut((pairs.j[q] as usize).wrapping_sub(lo)) {
                for c in 0..N {
                    a[c] += tj[c];
                }
            }
        }
        finish(o, k, s);
    }
}

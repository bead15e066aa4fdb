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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rayon::prelude::*;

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

/// Longest a thread that has finished its piece of a pass waits, spinning, for the others.
const SPIN: Duration = Duration::from_micros(200);

/// Runs `f` on every piece in parallel (one work item each) and combines the results with
/// `op` (which must not depend on the order of its operands' combination: sums of integers,
/// minima, maxima, flags — so the result does not depend on threads either).
///
/// A thread that finishes its piece when no piece is left to start spins (at most 200 µs)
/// until the others are done, as OpenMP runtimes do at a barrier: rayon would let it go to
/// sleep after a few µs of idling, and waking it for the next pass costs tens of µs on a
/// virtual machine — about one sleep and wake per pass was measured here (`perf stat -e
/// context-switches`), which held the 2-thread speed-up of the step at ~10⁴ particles to
/// ~1.6. Timing only: the results do not depend on it.
pub fn reduce_pieces<T: Send, R: Send>(
    pieces: Vec<T>,
    identity: impl Fn() -> R + Sync + Send,
    f: impl Fn(T) -> R + Sync,
    op: impl Fn(R, R) -> R + Sync + Send,
) -> R {
    let total = pieces.len();
    let (started, finished) = (AtomicUsize::new(0), AtomicUsize::new(0));
    pieces
        .into_par_iter()
        .with_max_len(1)
        .map(|piece| {
            started.fetch_add(1, Ordering::Relaxed);
            let r = f(piece);
            finished.fetch_add(1, Ordering::AcqRel);
            let t0 = Instant::now();
            // Only while every piece has been taken: otherwise this thread should take one.
            while started.load(Ordering::Relaxed) == total
                && finished.load(Ordering::Acquire) < total
                && t0.elapsed() < SPIN
            {
                std::hint::spin_loop();
            }
            r
        })
        .reduce(identity, op)
}

/// [`reduce_pieces`] summing counts.
pub fn sum_pieces<T: Send>(pieces: Vec<T>, f: impl Fn(T) -> usize + Sync) -> usize {
    reduce_pieces(pieces, || 0, f, |a, b| a + b)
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

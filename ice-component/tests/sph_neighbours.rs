//! The neighbour list and the pair sweeps: the vectorised kernel refresh gives the same bits
//! with every instruction set and as the scalar evaluation of a fresh build; the sweeps give
//! the same bits whatever the number of threads (and so whatever the split into ranges), and
//! agree with a plain gather of both sides to round-off.

mod common;

use common::with_threads;
use ice_component::dynamics::momentum::internal_acceleration;
use ice_component::sph::density::mass_density;
use ice_component::sph::kernel::{Gaussian, Kernel, WendlandC2};
use ice_component::sph::neighbours::Simd;
use ice_component::sph::{PairList, Particles};

fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// A jittered lattice of `side`² particles (spacing 1 km, h 0.8-1.2 km, random masses and
/// velocities).
fn cloud(side: usize, seed: u64) -> Particles {
    let d = 1000.0;
    let mut p = Particles::seed_lattice(0.0, 0.0, side, side, d, 1.0, 917.0, &|_, _| {
        Some((0.3, 0.9))
    });
    let mut s = seed;
    for k in 0..p.len() {
        p.x[k] += 0.3 * d * (lcg(&mut s) - 0.5);
        p.y[k] += 0.3 * d * (lcg(&mut s) - 0.5);
        p.sml[k] = d * (0.8 + 0.4 * lcg(&mut s));
        p.mass[k] *= 0.5 + lcg(&mut s);
        p.u[k] = 0.2 * (lcg(&mut s) - 0.5);
        p.v[k] = 0.2 * (lcg(&mut s) - 0.5);
        p.stress[k] = [
            1e4 * (lcg(&mut s) - 0.5),
            1e4 * (lcg(&mut s) - 0.5),
            1e4 * (lcg(&mut s) - 0.5),
        ];
    }
    p
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Refresh after a move with the baseline, AVX2 and AVX-512 builds of the loop: the same bits
/// for W, F and the count within the support, and the same bits as the scalar evaluation of a
/// list built afresh at the new positions (a build with the same skin finds the same pairs, as
/// the move is far below the skin).
/// The concrete kernel types are passed (not `dyn Kernel`), so the loops tested are the
/// vectorised ones the step runs.
#[test]
fn refresh_gives_the_same_bits_with_every_instruction_set() {
    eprintln!("this processor: {:?}", Simd::detect());
    refresh_case("gaussian", &Gaussian::new(3.0));
    refresh_case("wendland", &WendlandC2);
}

fn refresh_case<K: Kernel>(name: &str, k: &K) {
    {
        let mut p = cloud(40, 3);
        let skin = 300.0;
        let built = PairList::build_with_skin(&p.x, &p.y, &p.sml, k, skin);
        let mut s = 99u64;
        for i in 0..p.len() {
            p.x[i] += 20.0 * (lcg(&mut s) - 0.5);
            p.y[i] += 20.0 * (lcg(&mut s) - 0.5);
        }
        assert!(!built.is_stale(&p.x, &p.y, &p.sml, k.support()));
        let fresh = PairList::build_with_skin(&p.x, &p.y, &p.sml, k, skin);
        let mut results = Vec::new();
        for simd in [Simd::Baseline, Simd::Avx2, Simd::Avx512] {
            let mut list = built.clone();
            list.refresh_with(simd, &p.x, &p.y, &p.sml, k);
            results.push((simd, list));
        }
        let (_, base) = &results[0];
        assert!(base.inside() > 2 * p.len(), "{name}: too few pairs");
        for (simd, list) in &results[1..] {
            assert_eq!(bits(&list.w), bits(&base.w), "{name} {simd:?}: W differs");
            assert_eq!(
                bits(&list.gx),
                bits(&base.gx),
                "{name} {simd:?}: ∂W/∂x differs"
            );
            assert_eq!(
                bits(&list.gy),
                bits(&base.gy),
                "{name} {simd:?}: ∂W/∂y differs"
            );
            assert_eq!(list.inside(), base.inside(), "{name} {simd:?}");
        }
        // Same pairs as a fresh build (stored in another order: by cell scan at the new
        // positions), and the same bits as its scalar evaluation.
        let key = |l: &PairList| -> Vec<(u32, u32, u64, u64, u64)> {
            let mut v: Vec<_> = (0..l.len())
                .filter(|&q| l.w[q] > 0.0)
                .map(|q| {
                    let (w, gx, gy) = (l.w[q], l.gx[q], l.gy[q]);
                    (l.i[q], l.j[q], w.to_bits(), gx.to_bits(), gy.to_bits())
                })
                .collect();
            v.sort_unstable();
            v
        };
        assert_eq!(key(base), key(&fresh), "{name}: refresh and build disagree");
        assert_eq!(base.inside(), fresh.inside());
    }
}

/// Mass density and internal accelerations by the sweeps on 1-4 threads (40 000 particles:
/// 2, 4, 3 and 4 ranges) are bit-identical, and agree with gathering both sides of every pair
/// per particle to 1e-13 relative to the sum of the terms' magnitudes (round-off of ~30-term
/// sums in another order: a few 1e-16).
#[test]
fn sweeps_do_not_depend_on_threads_and_match_a_gather() {
    let k = Gaussian::new(3.0);
    let mut p = cloud(200, 5);
    let pairs = PairList::build_with_skin(&p.x, &p.y, &p.sml, &k, 150.0);
    let sm: Vec<[f64; 3]> = p.stress.iter().map(|s| s.map(|c| c * 1e-9)).collect();
    let run = |threads: usize, p: &mut Particles| {
        with_threads(threads, || {
            mass_density(p, &pairs, &k);
            let (mut acc, mut scratch) = (Vec::new(), Vec::new());
            internal_acceleration(p, &pairs, &sm, 0.0, &mut acc, &mut scratch);
            (p.dens.clone(), acc)
        })
    };
    let (dens1, acc1) = run(1, &mut p);
    for threads in 2..=4 {
        let (dens, acc) = run(threads, &mut p);
        assert_eq!(bits(&dens), bits(&dens1), "{threads} threads: M differs");
        let flat = |a: &[[f64; 2]]| a.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            flat(&acc),
            flat(&acc1),
            "{threads} threads: acceleration differs"
        );
    }
    let (mut worst_m, mut worst_a) = (0.0f64, 0.0f64);
    for i in 0..p.len() {
        let [m] = pairs.sum_of(i, |pr, o| [p.mass[o] * pr.w]);
        let m = p.mass[i] * k.self_value(p.sml[i]) + m;
        worst_m = worst_m.max((m - dens1[i]).abs() / m);
        let a = pairs.sum_of(i, |pr, o| {
            let t = [
                sm[i][0] + sm[o][0],
                sm[i][1] + sm[o][1],
                sm[i][2] + sm[o][2],
            ];
            let [gx, gy] = pr.gradient_at(i);
            let m = p.mass[o];
            let (ax, ay) = (m * (t[0] * gx + t[2] * gy), m * (t[2] * gx + t[1] * gy));
            [ax, ay, ax.hypot(ay)]
        });
        // Relative to the sum of the magnitudes of the terms (the sum itself may cancel).
        worst_a = worst_a.max((a[0] - acc1[i][0]).hypot(a[1] - acc1[i][1]) / a[2]);
    }
    eprintln!("sweep vs gather: M {worst_m:.1e}, acceleration {worst_a:.1e} (relative)");
    assert!(worst_m < 1e-13, "M: {worst_m:e}");
    assert!(worst_a < 1e-13, "acceleration: {worst_a:e}");
}

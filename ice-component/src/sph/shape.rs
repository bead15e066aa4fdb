//! Anisotropic (ellipsoidal) smoothing: each particle's kernel is W(r; H) = w(|H⁻¹ r|)/det H
//! with the smoothing tensor H = h S, h the particle's smoothing length (eq. 7, unchanged:
//! det H = h²) and S its *shape*, a symmetric tensor of determinant 1 (Owen, Villumsen,
//! Shapiro & Martel 1998, ASPH).
//!
//! Why: ice pushed onto a coast compacts along the push only, so a particle's neighbours end
//! 330-500 m apart along the flow and 1 km apart across it. An isotropic h that follows the
//! density shrinks to ≈ 500 m and no longer reaches the next row across (W(2h)/W(0) = e⁻⁴): the
//! rows decouple (issue 13). The shape follows the deformation of the particle's
//! neighbourhood, as a material ellipse does, so the kernel stays about one neighbour spacing
//! wide in every direction: B = H Hᵀ obeys dB/dt = L B + B Lᵀ with L the particle's velocity
//! gradient, and S is the square root of B scaled to determinant 1. The ratio of its axes
//! is held at most `aspect_max`.
//!
//! S is stored as [s_xx, s_xy, s_yy]; the identity [1, 0, 1] is the isotropic kernel.

use super::kernel::Kernel;

/// The isotropic shape.
pub const ROUND: [f64; 3] = [1.0, 0.0, 1.0];

/// The smoothing tensor h S of a particle, [h_xx, h_xy, h_yy] (m).
#[inline(always)]
pub fn tensor(h: f64, s: [f64; 3]) -> [f64; 3] {
    [h * s[0], h * s[1], h * s[2]]
}

/// The pair's smoothing tensor ½(H_i + H_j) (reduces to the isotropic h_ij = ½(h_i + h_j)).
#[inline(always)]
pub fn pair_tensor(hi: f64, si: [f64; 3], hj: f64, sj: [f64; 3]) -> [f64; 3] {
    [
        0.5 * (hi * si[0] + hj * sj[0]),
        0.5 * (hi * si[1] + hj * sj[1]),
        0.5 * (hi * si[2] + hj * sj[2]),
    ]
}

/// The shape with axis `long` (≥ 1) at `angle` (radians, anticlockwise from x) and 1/`long`
/// across it: R diag(long, 1/long) Rᵀ.
pub fn along(long: f64, angle: f64) -> [f64; 3] {
    let (a, b) = (long, 1.0 / long);
    let (c, s) = (angle.cos(), angle.sin());
    [
        a * c * c + b * s * s,
        (a - b) * c * s,
        a * s * s + b * c * c,
    ]
}

/// The length that bounds how far a kernel of smoothing length `h` and shape `s` reaches, in
/// units of the support: h times S's longer axis (h itself for a round kernel).
#[inline]
pub fn reach_length(h: f64, s: [f64; 3]) -> f64 {
    h * axes(s).1
}

/// The shorter and longer semi-axis of S (eigenvalues 1/λ and λ, λ ≥ 1).
#[inline]
pub fn axes(s: [f64; 3]) -> (f64, f64) {
    let mean = 0.5 * (s[0] + s[2]);
    let half = (0.25 * (s[0] - s[2]) * (s[0] - s[2]) + s[1] * s[1]).sqrt();
    (mean - half, mean + half)
}

/// W and ∇W (at r = r_i − r_j, the gradient with respect to r_i) of `kernel` with smoothing
/// tensor `hm`; zero beyond the support (|H⁻¹ r| ≥ support). For H = h I this is the isotropic
/// kernel, W(r, h) and F(r, h) r.
#[inline(always)]
pub fn value_and_gradient<K: Kernel + ?Sized>(
    kernel: &K,
    rx: f64,
    ry: f64,
    hm: [f64; 3],
) -> (f64, [f64; 2]) {
    let inv_det = 1.0 / (hm[0] * hm[2] - hm[1] * hm[1]);
    let (a, b, c) = (hm[2] * inv_det, -hm[1] * inv_det, hm[0] * inv_det);
    let (qx, qy) = (a * rx + b * ry, b * rx + c * ry);
    let eta2 = qx * qx + qy * qy;
    let support = kernel.support();
    if eta2 >= support * support {
        return (0.0, [0.0, 0.0]);
    }
    let (w1, f1) = kernel.value_and_factor(eta2, 1.0);
    let (w, f) = (w1 * inv_det, f1 * inv_det);
    (w, [f * (a * qx + b * qy), f * (b * qx + c * qy)])
}

/// The shape after a sub-step `dt` (s) of the velocity gradient `grad` = [∂u/∂x, ∂u/∂y, ∂v/∂x,
/// ∂v/∂y] (1/s): T = S² advanced by dT/dt = L T + T Lᵀ, scaled to determinant 1, its axis ratio
/// held at most `aspect_max` (of H; T's eigenvalues μ, 1/μ give H's axes in the ratio μ), and S
/// = √T. A step that would leave T not positive definite, or not finite, keeps the shape.
#[inline]
pub fn evolve(s: [f64; 3], grad: [f64; 4], dt: f64, aspect_max: f64) -> [f64; 3] {
    let [sxx, sxy, syy] = s;
    let (txx, txy, tyy) = (
        sxx * sxx + sxy * sxy,
        sxy * (sxx + syy),
        syy * syy + sxy * sxy,
    );
    let [ux, uy, vx, vy] = grad;
    let dxx = 2.0 * (ux * txx + uy * txy);
    let dyy = 2.0 * (vx * txy + vy * tyy);
    let dxy = ux * txy + uy * tyy + vx * txx + vy * txy;
    let (txx, txy, tyy) = (txx + dt * dxx, txy + dt * dxy, tyy + dt * dyy);
    let det = txx * tyy - txy * txy;
    if !(det > 0.0 && txx > 0.0 && det.is_finite()) {
        return s;
    }
    let scale = 1.0 / det.sqrt();
    let (mut txx, mut txy, mut tyy) = (txx * scale, txy * scale, tyy * scale);
    // Eigenvalues μ ≥ 1/μ of T (determinant 1): μ + 1/μ = tr T.
    let tr = txx + tyy;
    let mu = 0.5 * (tr + (tr * tr - 4.0).max(0.0).sqrt());
    if mu > aspect_max {
        // Same axes, ratio aspect_max: T = m1 e eᵀ + m2 (I − e eᵀ), e the long axis.
        let (m1, m2) = (aspect_max, 1.0 / aspect_max);
        // The eigenvector from the row of T − μI that is well conditioned: with txx ≥ tyy,
        // (μ − tyy, txy), whose first entry is at least txx − tyy; otherwise (txy, μ − txx).
        // (Taking (txy, μ − txx) always would lose μ − txx to round-off for a long axis near x
        // and turn the ellipse by 90°.)
        let (ex, ey) = if txx >= tyy {
            (mu - tyy, txy)
        } else {
            (txy, mu - txx)
        };
        let n = ex.hypot(ey);
        let (ex, ey) = (ex / n, ey / n);
        txx = m2 + (m1 - m2) * ex * ex;
        tyy = m2 + (m1 - m2) * ey * ey;
        txy = (m1 - m2) * ex * ey;
    }
    // √T for det T = 1: (T + I)/√(tr T + 2).
    let k = 1.0 / (txx + tyy + 2.0).sqrt();
    [(txx + 1.0) * k, txy * k, (tyy + 1.0) * k]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sph::kernel::Gaussian;

    /// H = h I gives the isotropic kernel and its gradient.
    #[test]
    fn a_round_tensor_is_the_isotropic_kernel() {
        let k = Gaussian::new(3.0);
        let h = 700.0;
        for (rx, ry) in [(0.0, 0.0), (300.0, -200.0), (1500.0, 400.0)] {
            let (w, g) = value_and_gradient(&k, rx, ry, tensor(h, ROUND));
            let (wi, fi) = k.value_and_factor(rx * rx + ry * ry, h);
            assert!((w - wi).abs() <= 1e-14 * wi.abs());
            assert!((g[0] - fi * rx).abs() <= 1e-14 * (fi * rx).abs() + 1e-30);
            assert!((g[1] - fi * ry).abs() <= 1e-14 * (fi * ry).abs() + 1e-30);
        }
    }

    /// An ellipse integrates to 1 and its gradient is the derivative of its value (central
    /// differences, 1e-6 relative).
    #[test]
    fn an_ellipse_is_normalised_and_its_gradient_is_the_derivative() {
        let k = Gaussian::new(3.0);
        let s = evolve(ROUND, [-1e-5, 3e-6, 1e-6, 2e-6], 3.0e4, 10.0);
        let hm = tensor(500.0, s);
        let (mut sum, d) = (0.0, 20.0);
        for a in -200..=200 {
            for b in -200..=200 {
                sum += value_and_gradient(&k, a as f64 * d, b as f64 * d, hm).0 * d * d;
            }
        }
        assert!((sum - 1.0).abs() < 2e-4, "∫W = {sum}");
        let (rx, ry, e) = (230.0, -410.0, 1e-3);
        let (_, g) = value_and_gradient(&k, rx, ry, hm);
        let dx = (value_and_gradient(&k, rx + e, ry, hm).0
            - value_and_gradient(&k, rx - e, ry, hm).0)
            / (2.0 * e);
        let dy = (value_and_gradient(&k, rx, ry + e, hm).0
            - value_and_gradient(&k, rx, ry - e, hm).0)
            / (2.0 * e);
        assert!((g[0] - dx).abs() < 1e-6 * g[0].abs(), "{g:?} {dx}");
        assert!((g[1] - dy).abs() < 1e-6 * g[1].abs(), "{g:?} {dy}");
    }

    /// Simple shear u = γ̇ y to a shear γ = 1: the material ellipse is B = F Fᵀ with F = [[1, γ],
    /// [0, 1]], B = [[1 + γ², γ], [γ, 1]] (determinant 1), so S = √B = (B + I)/√(tr B + 2). The
    /// explicit update over n = 10 000 sub-steps is first order, its error O(γ²/n) ≈ 1e-4:
    /// checked to 5e-4. The transposed gradient would give [[1, γ], [γ, 2]] and fail.
    #[test]
    fn simple_shear_gives_the_material_ellipse() {
        let (rate, t, n) = (1e-5, 1e5, 10_000);
        let mut s = ROUND;
        for _ in 0..n {
            s = evolve(s, [0.0, rate, 0.0, 0.0], t / n as f64, 10.0);
        }
        let g = rate * t;
        let b = [1.0 + g * g, g, 1.0];
        let k = 1.0 / (b[0] + b[2] + 2.0f64).sqrt();
        let want = [(b[0] + 1.0) * k, b[1] * k, (b[2] + 1.0) * k];
        for c in 0..3 {
            assert!((s[c] - want[c]).abs() < 5e-4, "{s:?} vs {want:?}");
        }
    }

    /// Uniaxial compression by a factor c along x (∂u/∂x = −ln c / t) turns a round shape into
    /// axes 1/√c along x and √c across (H ∝ the material ellipse √B, B = diag(1/c², 1) scaled
    /// to determinant 1). The explicit update's error over n sub-steps is (ln c)²/(2n) in
    /// ln S (6.0e-4 for c = 3, n = 1000), so each axis is checked to 1e-3 relative; the axis
    /// ratio is capped.
    #[test]
    fn uniaxial_compression_flattens_the_shape_along_the_push() {
        let (c, t, n) = (3.0f64, 86_400.0, 1000);
        let rate = -c.ln() / t;
        let mut s = ROUND;
        for _ in 0..n {
            s = evolve(s, [rate, 0.0, 0.0, 0.0], t / n as f64, 10.0);
        }
        assert!((s[0] * c.sqrt() - 1.0).abs() < 1e-3, "{s:?}");
        assert!((s[2] / c.sqrt() - 1.0).abs() < 1e-3, "{s:?}");
        assert!(s[1].abs() < 1e-12);
        let (lo, hi) = axes(s);
        assert!((lo * hi - 1.0).abs() < 1e-12);
        let mut capped = ROUND;
        for _ in 0..n {
            capped = evolve(capped, [rate, 0.0, 0.0, 0.0], t / n as f64, 2.0);
        }
        let (lo, hi) = axes(capped);
        assert!((hi / lo - 2.0).abs() < 1e-9, "{capped:?}");
        // Stretched along x with round-off shear, the capped shape keeps its long axis along x.
        let mut along = ROUND;
        for _ in 0..n {
            along = evolve(along, [-rate, 1e-22, 0.0, 0.0], t / n as f64, 2.0);
        }
        assert!(along[0] > along[2], "{along:?}");
        assert!((along[0] - 2f64.sqrt()).abs() < 1e-9, "{along:?}");
        // A rotation alone leaves the round shape round.
        let r = evolve(ROUND, [0.0, 1e-4, -1e-4, 0.0], 10.0, 10.0);
        assert!((r[0] - 1.0).abs() < 1e-12 && r[1].abs() < 1e-12 && (r[2] - 1.0).abs() < 1e-12);
    }
}

//! Wendland C2 kernel in 2-D with support 2h: with q = r/h,
//! W = 7/(4π h²) (1 − q/2)⁴ (1 + 2q) for q < 2, and ∇W = −(35/(4π h⁴)) (1 − q/2)³ r_vec.
//! Compact (no truncation error), positive-definite, no pairing instability.

use super::Kernel;

/// Wendland C2 kernel, support 2h.
#[derive(Clone, Copy, Debug, Default)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    fn support(&self) -> f64 {
        2.0
    }

    fn self_value(&self, h: f64) -> f64 {
        7.0 / (4.0 * std::f64::consts::PI) / (h * h)
    }

    #[inline(always)]
    fn value_and_factor(&self, r2: f64, h: f64) -> (f64, f64) {
        let inv_h2 = 1.0 / (h * h);
        let q = (r2 * inv_h2).sqrt();
        // Zero beyond the support without a branch (so pair loops vectorise).
        let a = (1.0 - 0.5 * q).max(0.0);
        let a3 = a * a * a;
        let w = 7.0 / (4.0 * std::f64::consts::PI) * inv_h2 * a3 * a * (1.0 + 2.0 * q);
        let f = -35.0 / (4.0 * std::f64::consts::PI) * inv_h2 * inv_h2 * a3;
        (w, f)
    }
}

//! The paper's Gaussian kernel (eq. 6): W = exp(−r²/h²)/(π h²), ∇W = −(2 r_vec/h²) W.
//!
//! Truncated at `cutoff` h without renormalisation: the missing mass is exp(−cutoff²)
//! (1.2e-4 at 3h, 1.8 % at 2h; PHYSICS.md §1).

use super::Kernel;

/// Gaussian kernel truncated at `cutoff` h.
#[derive(Clone, Copy, Debug)]
pub struct Gaussian {
    cutoff: f64,
}

impl Gaussian {
    /// A Gaussian cut at `cutoff` smoothing lengths.
    pub fn new(cutoff: f64) -> Gaussian {
        Gaussian { cutoff }
    }
}

impl Kernel for Gaussian {
    fn support(&self) -> f64 {
        self.cutoff
    }

    #[inline]
    fn value_and_factor(&self, r2: f64, h: f64) -> (f64, f64) {
        let inv_h2 = 1.0 / (h * h);
        let w = (-r2 * inv_h2).exp() * inv_h2 * std::f64::consts::FRAC_1_PI;
        (w, -2.0 * inv_h2 * w)
    }
}

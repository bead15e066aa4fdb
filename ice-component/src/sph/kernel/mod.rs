//! 2-D SPH kernels behind one trait: the paper's Gaussian (eq. 6) truncated at a configurable
//! cutoff, and the compact Wendland C2 for the speed/accuracy study.
//!
//! A kernel gives W(r, h) (1/m²) and the factor F(r, h) with ∇W = F · r_vec (1/m⁴), so a pair
//! needs one evaluation for both the value and the gradient.

pub mod gaussian;
pub mod wendland_c2;

pub use gaussian::Gaussian;
pub use wendland_c2::WendlandC2;

/// A radially symmetric 2-D kernel.
pub trait Kernel: Send + Sync {
    /// Support radius in units of h: W = 0 for r ≥ `support() * h`.
    fn support(&self) -> f64;
    /// W(r, h) and F(r, h) with ∇W(r_vec) = F r_vec, for r < support·h (callers check).
    fn value_and_factor(&self, r2: f64, h: f64) -> (f64, f64);
    /// W(0, h), the particle's own contribution.
    fn self_value(&self, h: f64) -> f64 {
        self.value_and_factor(0.0, h).0
    }
}

/// Which kernel a scene uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KernelChoice {
    /// The paper's Gaussian exp(−r²/h²)/(π h²), cut at `cutoff` h (default 3: loses e⁻⁹ ≈ 1.2e-4
    /// of its mass).
    Gaussian {
        /// Cutoff in units of h.
        cutoff: f64,
    },
    /// Wendland C2, support 2h (compact: no truncation, fewer neighbours).
    WendlandC2,
}

impl Default for KernelChoice {
    fn default() -> Self {
        KernelChoice::Gaussian { cutoff: 3.0 }
    }
}

impl KernelChoice {
    /// The kernel object.
    pub fn build(self) -> Box<dyn Kernel> {
        match self {
            KernelChoice::Gaussian { cutoff } => Box::new(Gaussian::new(cutoff)),
            KernelChoice::WendlandC2 => Box::new(WendlandC2),
        }
    }
}

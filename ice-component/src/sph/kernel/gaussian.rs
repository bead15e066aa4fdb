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

    fn self_value(&self, h: f64) -> f64 {
        std::f64::consts::FRAC_1_PI / (h * h)
    }

    #[inline(always)]
    fn value_and_factor(&self, r2: f64, h: f64) -> (f64, f64) {
        let inv_h2 = 1.0 / (h * h);
        let w = exp_neg(-r2 * inv_h2) * inv_h2 * std::f64::consts::FRAC_1_PI;
        (w, -2.0 * inv_h2 * w)
    }
}

/// e^x for x ≤ 0 (the Gaussian's argument), inlined: Cody-Waite reduction x = k ln 2 + r with
/// |r| ≤ ln 2 / 2 and a degree-12 Taylor polynomial of e^r (truncation < 2e-17, evaluated
/// by Estrin's scheme), then the exponent bits. Plain arithmetic, so the same bits on every machine; within 2 ulp of libm's
/// `exp` (tested), several times cheaper because it is inlined into the pair loop.
#[inline(always)]
pub fn exp_neg(x: f64) -> f64 {
    // Branch-free so that loops over many pairs vectorise: below −700 the result is flushed to 0
    // by a select at the end.
    let xc = x.max(-700.0);
    // fdlibm's split of ln 2: the high part has 32 trailing zero bits, so k·LN2_HI is exact.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // Round to nearest by the 1.5·2^52 trick: t's low mantissa bits hold k as an integer, so
    // 2^k is built with integer operations only (no float-to-integer conversion).
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let t = xc * std::f64::consts::LOG2_E + SHIFT;
    let k = t - SHIFT;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // Estrin's scheme: the degree-12 Taylor polynomial with a dependency chain of ~9
    // operations instead of Horner's 24.
    const C: [f64; 13] = [
        1.0,
        1.0,
        0.5,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40_320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let s0 = (C[0] + C[1] * r) + (C[2] + C[3] * r) * r2;
    let s1 = (C[4] + C[5] * r) + (C[6] + C[7] * r) * r2;
    let s2 = (C[8] + C[9] * r) + (C[10] + C[11] * r) * r2;
    let p = (s0 + s1 * r4) + (s2 + C[12] * r4) * r8;
    // k = bits(t) − bits(SHIFT) as a two's-complement integer (|k| ≤ 1010 < 2^51).
    let k_int = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let scale = f64::from_bits(k_int.wrapping_add(1023) << 52);
    let e = p * scale;
    if x < -700.0 { 0.0 } else { e }
}

#[cfg(test)]
mod tests {
    use super::exp_neg;

    #[test]
    fn exp_neg_agrees_with_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let x = -(i as f64) * 40.0 / 200_000.0 - 1e-7 * (i % 7) as f64;
            let (a, b) = (exp_neg(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 5e-16, "worst relative error {worst:e}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-800.0), 0.0);
    }
}

//! Seeded random numbers: every stochastic routine takes an explicit seed and uses
//! [`Rng`] = ChaCha8, so results are bit-for-bit reproducible on one machine.

use rand::{RngExt, SeedableRng};

/// The project's random number generator.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator seeded with `seed`.
pub fn seeded(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// A standard normal sample by the Box–Muller transform (two uniforms per sample; the second
/// variate is discarded so that the stream position depends only on the number of calls).
pub fn standard_normal(rng: &mut Rng) -> f64 {
    // u1 ∈ (0, 1]: avoid ln(0).
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A uniform sample in [0, 1).
pub fn uniform(rng: &mut Rng) -> f64 {
    rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_samples_have_unit_moments_and_repeat_per_seed() {
        let mut r = seeded(42);
        let xs: Vec<f64> = (0..200_000).map(|_| standard_normal(&mut r)).collect();
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(m.abs() < 0.01, "{m}");
        assert!((v - 1.0).abs() < 0.01, "{v}");
        let mut r2 = seeded(42);
        assert_eq!(xs[0].to_bits(), standard_normal(&mut r2).to_bits());
    }
}

//! Seeded random numbers, the crate's only source: every stochastic routine takes an explicit
//! seed and draws through this module, so results are bit-for-bit reproducible on every platform.
//!
//! - **Generator.** [`Rng`] = ChaCha8. [`seeded`] gives stream 0 of a seed; [`stream`] gives
//!   stream `s` of the same seed (an independent sequence: changing how much one stream draws
//!   never shifts another). The Lake Como simulator's purposes have named streams ([`Stream`]);
//!   EM restarts and k-means starts use stream r for restart r.
//! - **Uniforms.** [`uniform`] in [0, 1) with 53 random bits (the top 53 bits of one `u64`,
//!   exactly rand's `StandardUniform` for `f64`), [`uniform_open0`] in (0, 1], [`index`] in
//!   0..n.
//! - **Normals.** One Box–Muller kernel, √(−2 ln u₁) (cos 2πu₂, sin 2πu₂) with u₁ ∈ (0, 1], in
//!   two documented sampling policies, both kept because seeded results are pinned on each:
//!   [`standard_normal`] returns the cosine variate and discards the sine one (two uniforms per
//!   normal, so the stream position depends only on the number of calls: the LQG and solver
//!   tests and the benches); [`Random::normal`] keeps the sine variate as a spare for the next
//!   call (one uniform per normal: the Lake Como simulator, whose shipped fixture is
//!   regenerated from it byte for byte).

use rand::{RngExt, SeedableRng};

/// The project's random number generator.
pub type Rng = rand_chacha::ChaCha8Rng;

/// Stream 0 of `seed`.
pub fn seeded(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// Stream `stream` of `seed`: an independent sequence for each stream of one seed.
pub fn stream(seed: u64, stream: u64) -> Rng {
    let mut rng = seeded(seed);
    rng.set_stream(stream);
    rng
}

/// A uniform sample in [0, 1) with 53 random bits.
pub fn uniform(rng: &mut Rng) -> f64 {
    rng.random::<f64>()
}

/// A uniform sample in (0, 1] (safe under `ln`).
pub fn uniform_open0(rng: &mut Rng) -> f64 {
    1.0 - uniform(rng)
}

/// A uniform index in 0..n (n > 0).
pub fn index(rng: &mut Rng, n: usize) -> usize {
    rng.random_range(0..n)
}

/// Both variates of one Box–Muller draw: (√(−2 ln u₁) cos 2πu₂, √(−2 ln u₁) sin 2πu₂), u₁ drawn
/// first in (0, 1], then u₂ in [0, 1).
fn box_muller(rng: &mut Rng) -> (f64, f64) {
    let r = (-2.0 * uniform_open0(rng).ln()).sqrt();
    let phi = std::f64::consts::TAU * uniform(rng);
    (r * phi.cos(), r * phi.sin())
}

/// A standard normal sample by the Box–Muller transform (two uniforms per sample; the second
/// variate is discarded so that the stream position depends only on the number of calls).
pub fn standard_normal(rng: &mut Rng) -> f64 {
    box_muller(rng).0
}

/// An exponential variate with mean `mean`.
pub fn exponential(rng: &mut Rng, mean: f64) -> f64 {
    -mean * uniform_open0(rng).ln()
}

/// The named streams of one seed in the Lake Como simulator (the stream number is the
/// discriminant).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Inflow of the simulated history.
    HistoryInflow = 1,
    /// Decision noise of the operator in the simulated history.
    HistoryOperator = 2,
    /// Inflow of the training years of the policy-gradient optimisation.
    TrainingInflow = 3,
    /// Decision noise of the training years.
    TrainingOperator = 4,
    /// Inflow of the fresh years on which θ* is checked.
    CheckInflow = 5,
    /// Decision noise of the check years.
    CheckOperator = 6,
}

/// A seeded source of uniforms and standard normals that keeps Box–Muller's second variate as a
/// spare (one uniform per normal; see the module doc).
#[derive(Clone, Debug)]
pub struct Random {
    rng: Rng,
    spare: Option<f64>,
}

impl Random {
    /// The named stream `stream` of `seed`.
    pub fn new(seed: u64, stream: Stream) -> Self {
        Random::from_rng(self::stream(seed, stream as u64))
    }

    /// A source drawing from `rng`.
    pub fn from_rng(rng: Rng) -> Self {
        Random { rng, spare: None }
    }

    /// A uniform number in [0, 1) with 53 random bits ([`uniform`]).
    pub fn uniform(&mut self) -> f64 {
        uniform(&mut self.rng)
    }

    /// A uniform number in (0, 1] ([`uniform_open0`]).
    pub fn uniform_open0(&mut self) -> f64 {
        uniform_open0(&mut self.rng)
    }

    /// A standard normal N(0, 1): the cosine variate of a fresh Box–Muller draw, or the sine
    /// variate kept from the previous call.
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (z, spare) = box_muller(&mut self.rng);
        self.spare = Some(spare);
        z
    }

    /// An exponential variate with mean `mean` ([`exponential`]).
    pub fn exponential(&mut self, mean: f64) -> f64 {
        exponential(&mut self.rng, mean)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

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

    /// The formulas the callers were written with, bit for bit: any change here would shift
    /// pinned seeded results and the Lake Como fixture.
    #[test]
    fn draws_match_the_reference_formulas_bit_for_bit() {
        let mut a = stream(1946, Stream::HistoryInflow as u64);
        let mut b = a.clone();
        for _ in 0..1000 {
            let u = (b.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            assert_eq!(uniform(&mut a).to_bits(), u.to_bits());
        }
        // standard_normal: u1 = 1 − U, u2 = U, cosine only.
        let (mut a, mut b) = (seeded(7), seeded(7));
        for _ in 0..1000 {
            let u1 = 1.0 - b.random::<f64>();
            let u2 = b.random::<f64>();
            let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            assert_eq!(standard_normal(&mut a).to_bits(), z.to_bits());
        }
        // Random::normal: cosine, then the sine spare.
        let mut a = Random::new(3, Stream::CheckOperator);
        let mut b = stream(3, 6);
        for _ in 0..500 {
            let r = (-2.0 * (1.0 - b.random::<f64>()).ln()).sqrt();
            let phi = std::f64::consts::TAU * b.random::<f64>();
            assert_eq!(a.normal().to_bits(), (r * phi.cos()).to_bits());
            assert_eq!(a.normal().to_bits(), (r * phi.sin()).to_bits());
        }
        // Streams of one seed differ; the same stream repeats.
        assert_ne!(stream(5, 1).next_u64(), stream(5, 2).next_u64());
        assert_eq!(stream(5, 0).next_u64(), seeded(5).next_u64());
    }
}

//! Seeded random numbers for the simulator: uniforms from a ChaCha stream and standard normals
//! by the Box–Muller transform. Each purpose (inflow, operator noise, training years) draws from
//! its own ChaCha8 stream of the same seed, so changing one never shifts another, and the same
//! seed gives the same numbers bit for bit on every platform.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The streams of one seed.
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

/// A seeded source of uniforms and standard normals.
#[derive(Clone, Debug)]
pub struct Random {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl Random {
    /// The stream `stream` of `seed`.
    pub fn new(seed: u64, stream: Stream) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream as u64);
        Random { rng, spare: None }
    }

    /// A uniform number in [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform number in (0, 1].
    pub fn uniform_open0(&mut self) -> f64 {
        1.0 - self.uniform()
    }

    /// A standard normal N(0, 1) (Box–Muller: √(−2 ln u₁) cos 2πu₂ and its sine twin).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform_open0().ln()).sqrt();
        let phi = std::f64::consts::TAU * self.uniform();
        self.spare = Some(r * phi.sin());
        r * phi.cos()
    }

    /// An exponential variate with mean `mean`.
    pub fn exponential(&mut self, mean: f64) -> f64 {
        -mean * self.uniform_open0().ln()
    }
}

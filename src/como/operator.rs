//! The simulated operator: a linear-Gaussian policy on the scaled state.
//!
//! Decision a_t = θᵀ [s̃_t; 1] + σ ε_t, ε_t ~ N(0, 1), with s̃_t the state
//! s_t = (h_t, q_{t−1}, d_t, r_{t−1}, r_{t−2}) under a fixed affine scaling
//! s̃ = (s − low) / (high − low) ([`OperatorScaling`]). The release is the release function of
//! the decision ([`crate::como::hydrology::Lake::release`]); the decision, not the release, is the
//! policy's action. θ is indexed like [`crate::policy`]'s linear-Gaussian policy with one action
//! dimension: θ_i multiplies x_i of x = [s̃; 1] (the bias last).

use serde::{Deserialize, Serialize};

/// Number of state columns.
pub const STATE_DIM: usize = 5;
/// Number of policy parameters: one per state column plus the bias.
pub const N_PARAMS: usize = STATE_DIM + 1;

/// The fixed affine scaling of the operator's state: physical ranges, not data-dependent, so that
/// θ means the same for every simulated year. (The pipeline's min-max scaling of a dataset is
/// another affine map; a linear policy is linear under either.)
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OperatorScaling {
    /// Value mapped to 0, per state column.
    pub low: [f64; STATE_DIM],
    /// Value mapped to 1, per state column.
    pub high: [f64; STATE_DIM],
}

impl Default for OperatorScaling {
    /// Level −0.5…1.5 m, inflow 0…500 m³/s, demand 0…250 m³/s, releases 0…500 m³/s.
    fn default() -> Self {
        OperatorScaling {
            low: [-0.5, 0.0, 0.0, 0.0, 0.0],
            high: [1.5, 500.0, 250.0, 500.0, 500.0],
        }
    }
}

impl OperatorScaling {
    /// x = [s̃; 1], s̃_i = (s_i − low_i) · (1 / (high_i − low_i)) (as the daily loop computes it).
    pub fn features(&self, s: &[f64; STATE_DIM]) -> [f64; N_PARAMS] {
        let mut x = [1.0; N_PARAMS];
        for i in 0..STATE_DIM {
            x[i] = (s[i] - self.low[i]) * (1.0 / (self.high[i] - self.low[i]));
        }
        x
    }
}

/// A linear-Gaussian operator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Operator {
    /// θ (m³/s per unit of scaled state; the last entry is the bias in m³/s).
    pub theta: [f64; N_PARAMS],
    /// Decision noise σ (m³/s).
    pub sigma: f64,
}

impl Operator {
    /// The mean decision μ(s) = θᵀ x.
    pub fn mean_decision(&self, x: &[f64; N_PARAMS]) -> f64 {
        self.theta.iter().zip(x).map(|(t, v)| t * v).sum()
    }

    /// The decision a = θᵀ x + σ ε for a standard normal draw ε.
    pub fn decision(&self, x: &[f64; N_PARAMS], eps: f64) -> f64 {
        self.mean_decision(x) + self.sigma * eps
    }
}

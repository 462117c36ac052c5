//! The stochastic, cyclostationary inflow to the lake.
//!
//! q_t = exp(m(τ_t) + σ_q(τ_t) · z_t) + F_t, with τ_t the day of the year:
//!
//! - m(τ) = ln q̄(τ) − σ_q(τ)²/2, so that E[exp(m + σ_q z)] = q̄(τ), the mean annual cycle
//!   through the knots of [`InflowModel::mean_knots`]: low in winter, the snowmelt peak May–July,
//!   a recession in August–September and the autumn rainfall peak in October–November.
//! - z_t = z^fast_t + z^slow_t: two AR(1) processes in log space with unit total variance,
//!   z^fast_t = ρ_f z^fast_{t−1} + √(1 − ρ_f²) √(1 − v_s) ε_t (day-to-day persistence) and
//!   z^slow_t = ρ_s z^slow_{t−1} + √(1 − ρ_s²) √v_s η_t (wet and dry seasons, a share v_s of the
//!   variance).
//! - F_t: floods. Storm events arrive as a Poisson process of rate λ(τ) per day (higher in late
//!   spring and autumn); an event of magnitude M ~ Exp(mean M̄) adds M e^{−k/κ} to the inflow of
//!   its k-th day (k = 0, 1, …), a flood wave receding with time constant κ.

use serde::{Deserialize, Serialize};

use super::demand::interpolate;
use crate::base::rng::Random;

/// Parameters of the inflow model (calibrated to Lake Como 1946–2010; see docs/como.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InflowModel {
    /// Knots (day of year, mean inflow q̄ in m³/s) of the mean annual cycle without floods.
    pub mean_knots: Vec<(f64, f64)>,
    /// Knots (day of year, σ_q) of the log-space noise amplitude.
    pub sigma_knots: Vec<(f64, f64)>,
    /// Day-to-day persistence ρ_f of the fast log-space anomaly.
    pub rho_fast: f64,
    /// Persistence ρ_s of the slow (seasonal) anomaly.
    pub rho_slow: f64,
    /// Share v_s of the log-space variance in the slow anomaly.
    pub slow_share: f64,
    /// Knots (day of year, λ events per day) of the flood rate.
    pub flood_rate_knots: Vec<(f64, f64)>,
    /// Mean flood magnitude M̄ (m³/s).
    pub flood_mean: f64,
    /// Flood recession time constant κ (days).
    pub flood_recession: f64,
}

impl Default for InflowModel {
    fn default() -> Self {
        InflowModel {
            mean_knots: vec![
                (1.0, 84.0),
                (45.0, 74.0),
                (75.0, 80.0),
                (105.0, 115.0),
                (135.0, 222.0),
                (163.0, 300.0),
                (185.0, 262.0),
                (212.0, 188.0),
                (243.0, 140.0),
                (273.0, 132.0),
                (298.0, 168.0),
                (320.0, 160.0),
                (345.0, 104.0),
                (365.0, 84.0),
            ],
            sigma_knots: vec![
                (1.0, 0.38),
                (120.0, 0.50),
                (200.0, 0.45),
                (300.0, 0.62),
                (365.0, 0.38),
            ],
            rho_fast: 0.90,
            rho_slow: 0.995,
            slow_share: 0.35,
            flood_rate_knots: vec![
                (1.0, 0.002),
                (120.0, 0.010),
                (180.0, 0.012),
                (230.0, 0.006),
                (280.0, 0.020),
                (320.0, 0.020),
                (365.0, 0.002),
            ],
            flood_mean: 330.0,
            flood_recession: 3.0,
        }
    }
}

/// The running state of the inflow process (carried across years).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InflowState {
    z_fast: f64,
    z_slow: f64,
    flood: f64,
}

impl InflowModel {
    /// A state drawn from the stationary distribution of the anomalies, with no flood running.
    pub fn initial_state(&self, rng: &mut Random) -> InflowState {
        InflowState {
            z_fast: (1.0 - self.slow_share).sqrt() * rng.normal(),
            z_slow: self.slow_share.sqrt() * rng.normal(),
            flood: 0.0,
        }
    }

    /// The inflow of day `doy` (1–365) and the state advanced by one day.
    pub fn step(&self, state: &mut InflowState, doy: usize, rng: &mut Random) -> f64 {
        let tau = doy as f64;
        let (rf, rs) = (self.rho_fast, self.rho_slow);
        state.z_fast =
            rf * state.z_fast + ((1.0 - rf * rf) * (1.0 - self.slow_share)).sqrt() * rng.normal();
        state.z_slow =
            rs * state.z_slow + ((1.0 - rs * rs) * self.slow_share).sqrt() * rng.normal();
        let sigma = interpolate(&self.sigma_knots, tau);
        let mean = interpolate(&self.mean_knots, tau);
        let base = (mean.ln() - 0.5 * sigma * sigma + sigma * (state.z_fast + state.z_slow)).exp();
        // Floods: the running wave recedes, and a new storm may add to it.
        state.flood *= (-1.0 / self.flood_recession).exp();
        let u = rng.uniform();
        let magnitude = rng.exponential(self.flood_mean);
        if u < interpolate(&self.flood_rate_knots, tau) {
            state.flood += magnitude;
        }
        base + state.flood
    }

    /// `n_years` × 365 days of inflow from a fresh stationary state.
    pub fn generate(&self, n_years: usize, rng: &mut Random) -> Vec<f64> {
        let mut state = self.initial_state(rng);
        let mut out = Vec::with_capacity(n_years * 365);
        for _ in 0..n_years {
            for doy in 1..=365 {
                out.push(self.step(&mut state, doy, rng));
            }
        }
        out
    }
}

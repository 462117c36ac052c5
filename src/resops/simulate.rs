//! A change-free history of a real reservoir: its own inflows, in their own order, under one
//! release policy fitted to its whole record — the "real-hydrology" null of
//! `bench detection --scenario resops-change-free`. The truth is known (no change), the
//! hydrology is the dam's: storage carries over from year to year and wet and dry spells
//! persist exactly as observed.
//!
//! The policy is the linear-Gaussian BC of the dataset ([`LinearGaussian::fit`] with the
//! maximum-likelihood σ) on the state of [`super::pipeline`]: a_t = θᵀ[s_t; 1] + σ ε_t with
//! s_t = (x_{t−1}, I_{t−1}/R, O_{t−1}/R, sin, cos). The plant, per day t:
//!
//! ```text
//! O_t = max(0, R a_t)                              (no negative release)
//! S_t = S_{t−1} + c (I_t − O_t)                    (mass balance, c = 0.0864)
//! S_t > S_max: O_t += (S_t − S_max)/c, S_t = S_max  (spill at the largest observed storage)
//! S_t < S_min: O_t −= (S_min − S_t)/c, S_t = S_min  (no release below the smallest observed
//!                                                   storage; O_t stays ≥ 0)
//! ```
//!
//! with I_t the observed (or mass-balance reconstructed) inflow, S_max and S_min the largest and
//! smallest storage of the kept years, and S_0 the observed storage of the day before the first
//! kept year. Years follow the record's kept years; a gap between kept years restarts the
//! storage at the observed value (the record does not say what happened in between). The
//! features are recomputed from the simulated storage and release with the record's own scales,
//! so the simulated dataset is read exactly as the real one is.

use super::pipeline::{self, Scales};
use super::quality::MCM_PER_CMS_DAY;
use super::years::WaterYear;
use crate::base::rng;
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::policy::{GaussianBcOptions, LinearGaussian, SigmaRule};

/// The fitted plant and policy of one reservoir.
#[derive(Clone, Debug)]
pub struct ReservoirModel {
    /// The file, for names.
    pub file: String,
    /// The kept water years (their inflows drive every simulation).
    pub years: Vec<WaterYear>,
    /// The record's scales (the same features as the real dataset).
    pub scales: Scales,
    /// The policy fitted on every kept year.
    pub policy: LinearGaussian,
    /// Smallest and largest storage of the kept years (MCM).
    pub storage_bounds: [f64; 2],
    /// The discount of the dataset.
    pub gamma: f64,
}

impl ReservoirModel {
    /// Fits the policy of `years` (the kept water years of a reservoir).
    pub fn fit(file: &str, years: Vec<WaterYear>, gamma: f64) -> Result<Self> {
        let scales = pipeline::scales(file, &years)?;
        let data = pipeline::dataset(file, &years, &scales, gamma)?;
        let opts = GaussianBcOptions {
            sigma: SigmaRule::MaxLikelihood,
            ..GaussianBcOptions::default()
        };
        let (policy, _) = LinearGaussian::fit(&data.episodes, &opts)?;
        let all = years.iter().flat_map(|y| y.storage.iter().copied());
        let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s), b.max(s))
        });
        if !(lo.is_finite() && hi > lo) {
            return Err(Error::Degenerate(format!(
                "{file}: the storage of the kept years does not vary ({lo}..{hi}); nothing to \
                 simulate"
            )));
        }
        Ok(ReservoirModel {
            file: file.to_string(),
            years,
            scales,
            policy,
            storage_bounds: [lo, hi],
            gamma,
        })
    }

    /// One change-free history (module docs), seeded: the kept years with simulated storage
    /// and release, and its dataset.
    pub fn simulate(&self, seed: u64) -> Result<(Vec<WaterYear>, Dataset)> {
        let mut r = rng::seeded(seed);
        let (smax, rs) = (self.scales.storage_max, self.scales.release_scale);
        let [s_lo, s_hi] = self.storage_bounds;
        let c = MCM_PER_CMS_DAY;
        let mut out = Vec::with_capacity(self.years.len());
        let mut carry: Option<(f64, f64, f64, i64)> = None; // (S, I, O, day) of the last day
        let mut mean = [0.0];
        for y in &self.years {
            let [s0, i0, o0] = y
                .day_before
                .unwrap_or([y.storage[0], y.inflow[0], y.outflow[0]]);
            // Continue from the simulated day before when the years are consecutive.
            let (mut s_prev, mut i_prev, mut o_prev) = match carry {
                Some((s, i, o, day)) if day + 1 == y.first_day => (s, i, o),
                _ => (s0, i0, o0),
            };
            let n = y.len();
            let (mut storage, mut outflow) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for t in 0..n {
                let angle = std::f64::consts::TAU * t as f64 / 365.25;
                let s = [
                    s_prev / smax,
                    i_prev / rs,
                    o_prev / rs,
                    angle.sin(),
                    angle.cos(),
                ];
                self.policy.mean(&s, &mut mean);
                let a = mean[0] + self.policy.sigma * rng::standard_normal(&mut r);
                let inflow = y.inflow[t];
                let mut o = (rs * a).max(0.0);
                let mut st = s_prev + c * (inflow - o);
                if st > s_hi {
                    o += (st - s_hi) / c;
                    st = s_hi;
                } else if st < s_lo {
                    o = (o - (s_lo - st) / c).max(0.0);
                    st = s_prev + c * (inflow - o);
                }
                storage.push(st);
                outflow.push(o);
                (s_prev, i_prev, o_prev) = (st, inflow, o);
            }
            carry = Some((s_prev, i_prev, o_prev, y.first_day + n as i64 - 1));
            out.push(WaterYear {
                year: y.year,
                first_day: y.first_day,
                storage,
                inflow: y.inflow.clone(),
                outflow,
                day_before: Some([s0, i0, o0]),
                reconstructed_inflow_days: y.reconstructed_inflow_days,
                reconstructed_outflow_days: 0,
            });
        }
        // The day before each year is the simulated last day of the year before, when
        // consecutive.
        for k in 1..out.len() {
            if out[k - 1].first_day + out[k - 1].len() as i64 == out[k].first_day {
                let p = &out[k - 1];
                let last = p.len() - 1;
                out[k].day_before = Some([p.storage[last], p.inflow[last], p.outflow[last]]);
            }
        }
        let data = pipeline::dataset(
            &format!("{} (simulated, seed {seed})", self.file),
            &out,
            &self.scales,
            self.gamma,
        )?;
        Ok((out, data))
    }
}

/// The kept water years of a ResOpsUS file (loaded as [`super::load`] does, reconstruction
/// included), for [`ReservoirModel::fit`].
pub fn kept_years(
    path: &std::path::Path,
    settings: &super::ResopsSettings,
) -> Result<Vec<WaterYear>> {
    settings.validate()?;
    let (mut record, mut warnings) = super::read_record(path)?;
    if settings.reconstruct_inflow {
        super::reconstruct::inflow(&mut record);
    }
    if settings.reconstruct_outflow {
        super::reconstruct::outflow(&mut record);
    }
    let file = path.display().to_string();
    let (kept, _) = super::years::water_years(&file, &record, settings, &mut warnings);
    if kept.is_empty() {
        return Err(Error::input(path, "", "no water year is usable"));
    }
    Ok(kept)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn years() -> Vec<WaterYear> {
        // Three consecutive synthetic years: seasonal inflow, a release that follows storage.
        let mut out = Vec::new();
        let mut s = 50.0;
        let mut day = crate::resops::record::day_number(2000, 10, 1);
        for y in 2001..=2003 {
            let n = 365;
            let (mut st, mut inf, mut of) = (Vec::new(), Vec::new(), Vec::new());
            for t in 0..n {
                let season = (std::f64::consts::TAU * t as f64 / 365.25).sin();
                let i = 10.0 + 6.0 * season;
                let o = 9.0 + 0.05 * (s - 50.0) + 2.0 * season;
                s += MCM_PER_CMS_DAY * (i - o);
                st.push(s);
                inf.push(i);
                of.push(o);
            }
            out.push(WaterYear {
                year: y,
                first_day: day,
                storage: st,
                inflow: inf,
                outflow: of,
                day_before: None,
                reconstructed_inflow_days: 0,
                reconstructed_outflow_days: 0,
            });
            day += n as i64;
        }
        out
    }

    #[test]
    fn a_simulated_history_keeps_the_inflows_closes_the_balance_and_is_seeded() {
        let model = ReservoirModel::fit("synthetic", years(), 0.9999).unwrap();
        let (a, data) = model.simulate(7).unwrap();
        let (b, _) = model.simulate(7).unwrap();
        let (c, _) = model.simulate(8).unwrap();
        assert_eq!(a, b, "same seed, same history");
        assert_ne!(a, c);
        assert_eq!(data.episodes.len(), 3);
        let [lo, hi] = model.storage_bounds;
        for (sim, obs) in a.iter().zip(&model.years) {
            assert_eq!(sim.inflow, obs.inflow);
            assert!(sim.outflow.iter().all(|&o| o >= 0.0));
            assert!(sim
                .storage
                .iter()
                .all(|&s| s >= lo - 1e-9 && s <= hi + 1e-9));
        }
        // Mass balance day by day within each year.
        for y in &a {
            for t in 1..y.len() {
                let ds = y.storage[t] - y.storage[t - 1];
                let net = MCM_PER_CMS_DAY * (y.inflow[t] - y.outflow[t]);
                assert!((ds - net).abs() < 1e-9, "day {t}: {ds} {net}");
            }
        }
    }
}

//! Kept water years → a [`Dataset`]: state, action and reward features of a reservoir without a
//! known demand curve (docs/reservoirs.md has the equations and the reasons).
//!
//! Scales, from the kept years as a whole (the same for every episode):
//! S_max = the largest storage, R = the mean outflow; x_t = S_t / S_max is the storage fraction.
//!
//! - State s_t = (x_{t−1}, I_{t−1}/R, O_{t−1}/R, sin 2πd_t/365.25, cos 2πd_t/365.25): what is
//!   known at the start of day t (d_t = day of the water year, 0 on 1 October). No value of day
//!   t is in the state: ResOpsUS inflows are often back-computed as O_t + ΔS_t, so I_t and S_t
//!   together would give the release away.
//! - Action a_t = O_t / R (continuous, one dimension).
//! - Features, each ≤ 0:
//!   φ_supply = −max(0, τ(d_t) − O_t)/R, τ the seasonal target: the median release of the whole
//!   record's kept days within ±7 calendar days of d_t;
//!   φ_flood = −[max(0, x_t − x_hi)/(1 − x_hi) + max(0, O_t − O_hi)/R], x_hi and O_hi the 90th
//!   percentiles of storage fraction and release over the kept days;
//!   φ_drought = −max(0, x_lo − x_t)/x_lo, x_lo the 10th percentile of storage fraction.
//!
//! The thresholds come from the whole record, never from one period, so a regime does not see
//! its own statistics in its features.

use serde::{Deserialize, Serialize};

use super::record::civil;
use super::years::WaterYear;
use crate::base::stats::quantile;
use crate::data::{Actions, Dataset, Episode};
use crate::error::{Error, Result};

/// State column names, in order.
pub const STATE_NAMES: [&str; 5] = [
    "storage_prev",
    "inflow_prev",
    "release_prev",
    "season_sin",
    "season_cos",
];

/// Reward feature names, in order.
pub const FEATURE_NAMES: [&str; 3] = ["supply_shortfall", "flood", "drought"];

/// Half-width (days) of the calendar window of the seasonal release target.
pub const TARGET_WINDOW_DAYS: usize = 7;

/// The record-wide scales and thresholds the features use (all from the kept years).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// S_max: the largest storage (MCM).
    pub storage_max: f64,
    /// R: the mean release (m³/s).
    pub release_scale: f64,
    /// x_hi: 90th percentile of the storage fraction.
    pub storage_high: f64,
    /// x_lo: 10th percentile of the storage fraction.
    pub storage_low: f64,
    /// O_hi: 90th percentile of the release (m³/s).
    pub release_high: f64,
    /// τ: the seasonal release target (m³/s) per calendar day of a 365-day year (index 0 = 1
    /// January; 29 February shares 28 February's).
    pub target: Vec<f64>,
}

/// Calendar index 0..365 of a day number (29 February → 28 February's index).
fn calendar_index(day: i64) -> usize {
    const START: [usize; 12] = [0, 31, 59, 90, 120, 151, 181, 212, 243, 273, 304, 334];
    let (_, m, d) = civil(day);
    let d = if m == 2 && d == 29 { 28 } else { d };
    START[m as usize - 1] + d as usize - 1
}

/// The scales of the kept years; an error when the storage or the release is never positive.
pub fn scales(file: &str, years: &[WaterYear]) -> Result<Scales> {
    if years.iter().all(WaterYear::is_empty) {
        return Err(Error::input(file, "", "no kept water year to scale by"));
    }
    let storage: Vec<f64> = years
        .iter()
        .flat_map(|y| y.storage.iter().copied())
        .collect();
    let release: Vec<f64> = years
        .iter()
        .flat_map(|y| y.outflow.iter().copied())
        .collect();
    let storage_max = storage.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let release_scale = release.iter().sum::<f64>() / release.len() as f64;
    if storage_max <= 0.0 {
        return Err(Error::input(
            file,
            "column `storage`",
            format!("the largest storage of the kept water years is {storage_max} (expected > 0)"),
        ));
    }
    if release_scale <= 0.0 {
        return Err(Error::input(
            file,
            "column `outflow`",
            format!(
                "the mean outflow of the kept water years is {release_scale} m³/s (expected > 0)"
            ),
        ));
    }
    let mut fractions: Vec<f64> = storage.iter().map(|s| s / storage_max).collect();
    fractions.sort_by(f64::total_cmp);
    let mut sorted_release = release.clone();
    sorted_release.sort_by(f64::total_cmp);
    let mut by_day: Vec<Vec<f64>> = vec![Vec::new(); 365];
    for y in years {
        for (t, &o) in y.outflow.iter().enumerate() {
            by_day[calendar_index(y.first_day + t as i64)].push(o);
        }
    }
    let target = (0..365)
        .map(|k| {
            let mut w: Vec<f64> = (0..=2 * TARGET_WINDOW_DAYS)
                .flat_map(|j| {
                    by_day[(k + 365 + j - TARGET_WINDOW_DAYS) % 365]
                        .iter()
                        .copied()
                })
                .collect();
            w.sort_by(f64::total_cmp);
            quantile(&w, 0.5)
        })
        .collect();
    Ok(Scales {
        storage_max,
        release_scale,
        storage_high: quantile(&fractions, 0.9),
        storage_low: quantile(&fractions, 0.1),
        release_high: quantile(&sorted_release, 0.9),
        target,
    })
}

/// The reward features (supply shortfall, flood, drought) of a day with storage fraction `x`,
/// release `o` (m³/s) and seasonal target `tau` (m³/s).
pub fn features(sc: &Scales, x: f64, o: f64, tau: f64) -> [f64; 3] {
    let r = sc.release_scale;
    let band = if sc.storage_high < 1.0 {
        1.0 - sc.storage_high
    } else {
        1.0
    };
    let low = if sc.storage_low > 0.0 {
        sc.storage_low
    } else {
        1.0
    };
    [
        -(tau - o).max(0.0) / r,
        -((x - sc.storage_high).max(0.0) / band + (o - sc.release_high).max(0.0) / r),
        -(sc.storage_low - x).max(0.0) / low,
    ]
}

/// One episode per kept water year, labelled with its year.
pub fn dataset(file: &str, years: &[WaterYear], sc: &Scales, gamma: f64) -> Result<Dataset> {
    let (smax, r) = (sc.storage_max, sc.release_scale);
    let mut episodes = Vec::with_capacity(years.len());
    for y in years {
        let n = y.len();
        let mut states = Vec::with_capacity(5 * n);
        let mut actions = Vec::with_capacity(n);
        let mut feats = Vec::with_capacity(3 * n);
        let [s_before, i_before, o_before] =
            y.day_before
                .unwrap_or([y.storage[0], y.inflow[0], y.outflow[0]]);
        for t in 0..n {
            let (s_prev, i_prev, o_prev) = if t == 0 {
                (s_before, i_before, o_before)
            } else {
                (y.storage[t - 1], y.inflow[t - 1], y.outflow[t - 1])
            };
            let angle = std::f64::consts::TAU * t as f64 / 365.25;
            states.extend_from_slice(&[
                s_prev / smax,
                i_prev / r,
                o_prev / r,
                angle.sin(),
                angle.cos(),
            ]);
            actions.push(y.outflow[t] / r);
            let tau = sc.target[calendar_index(y.first_day + t as i64)];
            feats.extend_from_slice(&features(sc, y.storage[t] / smax, y.outflow[t], tau));
        }
        episodes.push(Episode::new(
            &format!("{file}, WY {}", y.year),
            5,
            states,
            Actions::Continuous {
                dim: 1,
                values: actions,
            },
            3,
            feats,
        )?);
    }
    Dataset::new(
        file,
        episodes,
        FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        STATE_NAMES.iter().map(|s| s.to_string()).collect(),
        years.iter().map(|y| y.year.to_string()).collect(),
        gamma,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resops::record::day_number;

    #[test]
    fn calendar_index_pools_the_leap_day() {
        assert_eq!(calendar_index(day_number(1987, 1, 1)), 0);
        assert_eq!(calendar_index(day_number(1988, 2, 29)), 58);
        assert_eq!(calendar_index(day_number(1988, 3, 1)), 59);
        assert_eq!(calendar_index(day_number(1987, 12, 31)), 364);
    }
}

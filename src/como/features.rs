//! Reward features of the Lake Como operator (paper eqs. 16–18, as specified in issue 4) and the
//! state s_t = (h_t, q_{t−1}, d_t, r_{t−1}, r_{t−2}) (eq. 19).
//!
//! Feature order everywhere: deficit, flood, drought. Every feature is ≤ 0 (a penalty) and
//! depends only on the day's release r_t (and demand d_t): the lake enters through the release
//! function, which decides which releases are feasible.

use super::table::DailyRecord;

/// Names of the reward features, in order.
pub const FEATURE_NAMES: [&str; 3] = ["deficit", "flood", "drought"];

/// Names of the state columns, in order.
pub const STATE_NAMES: [&str; 5] = [
    "level",
    "inflow_prev",
    "demand",
    "release_prev",
    "release_prev2",
];

/// Minimum environmental flow kept in the river before any user is served (m³/s).
pub const MEF: f64 = 5.0;
/// Flood feature: releases at or above r̄F carry no flood penalty (m³/s).
pub const FLOOD_HIGH: f64 = 120.0;
/// Flood feature: releases below r̲F carry the full penalty −1 (m³/s).
pub const FLOOD_LOW: f64 = 5.0;
/// Drought feature: releases above r̄L carry the full penalty −1 (m³/s).
pub const DROUGHT_HIGH: f64 = 500.0;
/// Drought feature: releases below r̲L carry no drought penalty (m³/s).
pub const DROUGHT_LOW: f64 = 5.0;

/// Supply deficit φ^D_t = −max(d_t − max(r_t − 5, 0), 0) / max(d): the demand not covered by
/// the release in excess of the environmental flow, relative to the largest demand `d_max`.
pub fn deficit(release: f64, demand: f64, d_max: f64) -> f64 {
    -(demand - (release - MEF).max(0.0)).max(0.0) / d_max
}

/// Flood penalty φ^F_t (eq. 17): 0 for r > r̄F, −((r̄F − r)/(r̄F − r̲F))² for r̲F ≤ r ≤ r̄F,
/// −1 below r̲F. Small releases keep the lake high, which floods Como.
pub fn flood(release: f64) -> f64 {
    if release > FLOOD_HIGH {
        0.0
    } else if release >= FLOOD_LOW {
        let x = (FLOOD_HIGH - release) / (FLOOD_HIGH - FLOOD_LOW);
        -x * x
    } else {
        -1.0
    }
}

/// Drought penalty φ^L_t (eq. 18): 0 for r < r̲L, −((r − r̲L)/(r̄L − r̲L))² for
/// r̲L ≤ r ≤ r̄L, −1 above r̄L. Large releases empty the lake ahead of a drought.
pub fn drought(release: f64) -> f64 {
    if release < DROUGHT_LOW {
        0.0
    } else if release <= DROUGHT_HIGH {
        let x = (release - DROUGHT_LOW) / (DROUGHT_HIGH - DROUGHT_LOW);
        -x * x
    } else {
        -1.0
    }
}

/// The feature vector (deficit, flood, drought) of a day.
pub fn features(release: f64, demand: f64, d_max: f64) -> [f64; 3] {
    [
        deficit(release, demand, d_max),
        flood(release),
        drought(release),
    ]
}

/// The state of day t from the last three days: (h_t, q_{t−1}, d_t, r_{t−1}, r_{t−2}).
pub fn state(today: &DailyRecord, yesterday: &DailyRecord, two_days_ago: &DailyRecord) -> [f64; 5] {
    [
        today.level,
        yesterday.inflow,
        today.demand,
        yesterday.release,
        two_days_ago.release,
    ]
}

/// The unscaled state of every day of a record, in order. Days before the record's first day
/// repeat its first day (as the authors' notebook does): s_0 = (h_0, q_0, d_0, r_0, r_0) and
/// s_1 = (h_1, q_0, d_1, r_0, r_0). Year boundaries are not special: 1 January's state holds
/// the previous 31 December's inflow and releases.
pub fn states(rows: &[DailyRecord]) -> Vec<[f64; 5]> {
    (0..rows.len())
        .map(|t| {
            state(
                &rows[t],
                &rows[t.saturating_sub(1)],
                &rows[t.saturating_sub(2)],
            )
        })
        .collect()
}

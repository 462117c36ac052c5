//! The lake: storage ↔ level, the release function and the mass balance (paper eq. 15).
//!
//! - Storage above the level datum: S = A · h with the lake surface A (m², constant over the
//!   range of levels that matter). A = 145.9 km²; the regulation range [h̲, h̄] = [−0.25, 1.24] m
//!   holds A · (h̄ − h̲) = 217 Mm³, and the ramps below and above it (to h_dead = −0.45 m and
//!   h̄ + δ = 1.64 m) another 88 Mm³. (The paper's 254 Mm³ is [−0.50, 1.24] m; with it the optimal
//!   operators drain the lake to −0.3 m every March, against about 0.0 m on record: the regulation
//!   range is the calibration lever of the level statistics, see docs/como.md.)
//! - Free outflow with the dam's gates fully open, growing with the level:
//!   r_free(h) = c · (h + h₀)², c and h₀ such that r_free(−0.50 m) = 250 m³/s and r_free(2.64 m) ≈ 918
//!   m³/s (the largest release on record at the highest level on record).
//! - Largest feasible release r_max(h): r_free(h) within and above the regulation range; below it
//!   the allowed outflow falls linearly to the environmental flow at h_dead = h̲ − 0.20 m (below
//!   the regulation range the outlet is progressively restricted; at h_dead only the environmental
//!   flow may leave the lake).
//! - Smallest feasible release r_min(h): the environmental flow (5 m³/s) within and below the
//!   regulation range; above it the gates are opened progressively over δ = 0.4 m,
//!   r_min(h) = 5 + (r_free(h) − 5) · min((h − h̄)/δ, 1), and from h̄ + δ on they stand fully
//!   open and the lake spills r_free(h).
//!
//! Why ramps and why these widths: a forced release that depends on the level closes a feedback
//! loop h_{t+1} = h_t − (86400/A) r(h_t) + …; a perturbation of the level is multiplied by
//! 1 − (86400/A)·dr/dh each day, which is stable only if |dr/dh| < 2A/86400 ≈ 3380 m³/s per m
//! (the bottom ramp: ≈ 1430; the spill ramp: ≤ 1900; the test checks both). A jump (5 →
//! r_free(h̄) ≈ 570 m³/s at h̄) or a ramp of a few centimetres makes the level oscillate in and
//! out of the ramp, and the expected return on common random numbers becomes a rough, nearly
//! discontinuous function of the operator's parameters that defeats any
//! derivative-based optimiser.
//! - Release function: r_t = clamp(a_t, r_min(h_t), r_max(h_t)), evaluated once a day on the
//!   level at the start of the day, and the mass balance S_{t+1} = S_t + 86400 (q_t − r_t).
//!
//! Why these constraints: the reward features see only the release, so the lake matters to the
//! operator only through them. Being at either end is costly for every regime (below h̲: only
//! 5 m³/s, a full deficit and flood penalty; above h̄: a forced release above 500 m³/s, the full
//! drought penalty), which keeps optimal operators inside the range, where decision = release.

use serde::{Deserialize, Serialize};

/// Seconds in a day: a flow of 1 m³/s for a day is 86 400 m³.
pub const SECONDS_PER_DAY: f64 = 86_400.0;

/// The lake's geometry and outlet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lake {
    /// Lake surface A (m²).
    pub surface: f64,
    /// Lower end h̲ of the regulation range (m).
    pub level_low: f64,
    /// Upper end h̄ of the regulation range (m).
    pub level_high: f64,
    /// Dead level: no release is possible at or below it (m).
    pub level_dead: f64,
    /// Rating-curve coefficient c (m³/s per m²).
    pub outflow_coefficient: f64,
    /// Rating-curve offset h₀ (m).
    pub outflow_offset: f64,
    /// Minimum environmental flow (m³/s).
    pub min_flow: f64,
    /// Height δ above h̄ over which the gates are opened progressively (m).
    pub spill_ramp: f64,
    /// Catchment area (m²), reported only (the inflow model is calibrated in m³/s).
    pub catchment: f64,
}

impl Default for Lake {
    fn default() -> Self {
        // r_free(−0.50) = 250 and r_free(2.64) = 918: (2.64 + h₀)/(h₀ − 0.5) = √(918/250).
        let ratio = (918.0f64 / 250.0).sqrt();
        let offset = (2.64 + 0.5 * ratio) / (ratio - 1.0);
        Lake {
            surface: 145.9e6,
            level_low: -0.25,
            level_high: 1.24,
            level_dead: -0.45,
            outflow_coefficient: 250.0 / ((offset - 0.5) * (offset - 0.5)),
            outflow_offset: offset,
            min_flow: 5.0,
            spill_ramp: 0.4,
            catchment: 4552.0e6,
        }
    }
}

impl Lake {
    /// Storage S = A h (m³) of a level h (m).
    pub fn storage(&self, level: f64) -> f64 {
        self.surface * level
    }

    /// Level h = S / A (m) of a storage S (m³).
    pub fn level(&self, storage: f64) -> f64 {
        storage / self.surface
    }

    /// Active storage A (h̄ − h̲) (m³).
    pub fn active_storage(&self) -> f64 {
        self.surface * (self.level_high - self.level_low)
    }

    /// Free outflow r_free(h) = c (h + h₀)² with the gates fully open (m³/s).
    pub fn free_outflow(&self, level: f64) -> f64 {
        let x = (level + self.outflow_offset).max(0.0);
        self.outflow_coefficient * x * x
    }

    /// Largest feasible release r_max(h) (m³/s): r_free(h) within and above the regulation
    /// range; below it the allowed outflow falls linearly to the environmental flow at h_dead.
    pub fn max_release(&self, level: f64) -> f64 {
        if level >= self.level_low {
            self.free_outflow(level)
        } else if level > self.level_dead {
            let ramp = (level - self.level_dead) / (self.level_low - self.level_dead);
            self.min_flow.max(self.free_outflow(self.level_low) * ramp)
        } else {
            self.min_flow
        }
    }

    /// Smallest feasible release r_min(h) (m³/s): the environmental flow within and below the
    /// regulation range; above it 5 + (r_free(h) − 5) · min((h − h̄)/δ, 1) (gates opened
    /// progressively over δ, then fully open: the lake spills r_free(h)).
    pub fn min_release(&self, level: f64) -> f64 {
        if level > self.level_high {
            let open = ((level - self.level_high) / self.spill_ramp).min(1.0);
            self.min_flow + (self.free_outflow(level) - self.min_flow) * open
        } else {
            self.min_flow
        }
    }

    /// The release function r = clamp(a, r_min(h), r_max(h)): the feasible release closest to
    /// the decision `a`.
    pub fn release(&self, level: f64, decision: f64) -> f64 {
        let lo = self.min_release(level);
        let hi = self.max_release(level);
        decision.max(lo).min(hi)
    }

    /// One day of the mass balance: S_{t+1} = S_t + 86400 (q_t − r_t), as levels (m).
    pub fn next_level(&self, level: f64, inflow: f64, release: f64) -> f64 {
        self.level(self.storage(level) + SECONDS_PER_DAY * (inflow - release))
    }
}

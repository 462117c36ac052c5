//! The paper's Lake Como pipeline: a daily table → a [`Dataset`] of one episode per year.
//!
//! - 29 February is merged into 1 March ([`DailyTable::merge_leap_days`]): 365 steps a year.
//! - State s_t = (h_t, q_{t−1}, d_t, r_{t−1}, r_{t−2}) ([`features::states`]), each column min-max
//!   scaled over the whole dataset to [0, 1]: s̃ = (s − min) / (max − min).
//! - Action: the release r_t in m³/s, unscaled (the authors clone the release itself; the state
//!   scaling does not change which linear policies can be represented).
//! - Features (deficit, flood, drought) from r_t and d_t, either as defined
//!   ([`FeatureScaling::Raw`]) or each min-max scaled over the dataset to [−1, 0]
//!   ([`FeatureScaling::MinMax`], the authors' notebook): φ̃ = (φ − max φ) / (max φ − min φ).
//! - Labels: the year. Discount γ (default 0.9999).
//!
//! Degenerate scaling: a column that is constant over the dataset has max = min; it is mapped to
//! 0 and reported in [`MinMaxScaler::constant_columns`], never divided by zero.

use serde::{Deserialize, Serialize};

use super::features::{self, FEATURE_NAMES, STATE_NAMES};
use super::table::DailyTable;
use crate::data::{Actions, Dataset, Episode};
use crate::error::{Error, Result};

/// The authors' discount factor.
pub const DEFAULT_GAMMA: f64 = 0.9999;

/// How the reward features are scaled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FeatureScaling {
    /// Features as defined by eqs. 16–18 (deficit divided by max d).
    #[default]
    Raw,
    /// Each feature min-max scaled to [−1, 0] over the dataset (the authors' notebook).
    MinMax,
}

/// Settings of the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineSettings {
    /// Discount factor γ.
    pub gamma: f64,
    /// Feature scaling.
    pub feature_scaling: FeatureScaling,
}

impl PipelineSettings {
    /// Checks every setting is in range (0 < gamma ≤ 1): [`Error::Setting`] otherwise.
    pub fn validate(&self) -> Result<()> {
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(Error::setting("gamma", self.gamma, "0 < gamma ≤ 1"));
        }
        Ok(())
    }
}

impl Default for PipelineSettings {
    fn default() -> Self {
        PipelineSettings {
            gamma: DEFAULT_GAMMA,
            feature_scaling: FeatureScaling::Raw,
        }
    }
}

/// Per-column min and max of a min-max scaling, kept so it can be reported and reused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MinMaxScaler {
    /// Column names.
    pub names: Vec<String>,
    /// Column minima.
    pub min: Vec<f64>,
    /// Column maxima.
    pub max: Vec<f64>,
    /// The target interval's lower end: 0 for states ([0, 1]), −1 for features ([−1, 0]).
    pub target_low: f64,
}

impl MinMaxScaler {
    /// Fits the scaler to rows of `names.len()` columns (row-major).
    pub fn fit(names: &[&str], rows: &[f64], target_low: f64) -> Self {
        let k = names.len();
        let mut min = vec![f64::INFINITY; k];
        let mut max = vec![f64::NEG_INFINITY; k];
        for row in rows.chunks_exact(k) {
            for j in 0..k {
                min[j] = min[j].min(row[j]);
                max[j] = max[j].max(row[j]);
            }
        }
        MinMaxScaler {
            names: names.iter().map(|s| s.to_string()).collect(),
            min,
            max,
            target_low,
        }
    }

    /// x̃_j = low + (x_j − min_j) / (max_j − min_j), with low the target interval's lower end
    /// (the interval has length 1). A constant column (max_j = min_j) maps to 0: a constant
    /// state carries no information, and a constant penalty none about the trade-off.
    pub fn transform(&self, row: &mut [f64]) {
        for (j, x) in row.iter_mut().enumerate() {
            let span = self.max[j] - self.min[j];
            *x = if span > 0.0 {
                self.target_low + (*x - self.min[j]) / span
            } else {
                0.0
            };
        }
    }

    /// Names of the columns that are constant over the data (scaled to 0).
    pub fn constant_columns(&self) -> Vec<String> {
        (0..self.names.len())
            .filter(|&j| self.max[j] <= self.min[j])
            .map(|j| self.names[j].clone())
            .collect()
    }
}

/// The pipeline's output: the dataset plus the scalings that produced it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComoDataset {
    /// One episode per year, labelled by the year.
    pub dataset: Dataset,
    /// The state scaling (fitted over the whole dataset).
    pub state_scaler: MinMaxScaler,
    /// The feature scaling, for [`FeatureScaling::MinMax`].
    pub feature_scaler: Option<MinMaxScaler>,
    /// max d over the dataset, the deficit's denominator.
    pub demand_max: f64,
    /// The calendar years, one per episode.
    pub years: Vec<i32>,
}

/// Runs the pipeline on a daily table. `what` names the source in errors (the file).
pub fn build_dataset(
    table: &DailyTable,
    what: &str,
    settings: PipelineSettings,
) -> Result<ComoDataset> {
    settings.validate()?;
    let table = table.merge_leap_days();
    let rows = table.rows();
    let demand_max = rows.iter().map(|r| r.demand).fold(0.0, f64::max);
    if demand_max <= 0.0 {
        return Err(Error::input(
            what,
            "column 'demand'",
            "every demand is 0: the deficit feature −max(d − max(r − 5, 0), 0)/max(d) is undefined (expected some demand > 0)",
        ));
    }
    let mut states: Vec<f64> = features::states(rows).into_iter().flatten().collect();
    let state_scaler = MinMaxScaler::fit(&STATE_NAMES, &states, 0.0);
    for s in states.chunks_exact_mut(STATE_NAMES.len()) {
        state_scaler.transform(s);
    }
    let mut phi: Vec<f64> = rows
        .iter()
        .flat_map(|r| features::features(r.release, r.demand, demand_max))
        .collect();
    let feature_scaler = match settings.feature_scaling {
        FeatureScaling::Raw => None,
        FeatureScaling::MinMax => {
            let sc = MinMaxScaler::fit(&FEATURE_NAMES, &phi, -1.0);
            for f in phi.chunks_exact_mut(FEATURE_NAMES.len()) {
                sc.transform(f);
            }
            Some(sc)
        }
    };
    let (ds, q) = (STATE_NAMES.len(), FEATURE_NAMES.len());
    let mut episodes = Vec::new();
    let mut years = Vec::new();
    let mut start = 0;
    for (year, days) in table.year_slices() {
        let n = days.len();
        let end = start + n;
        let ep = Episode::new(
            &format!("{what}, year {year}"),
            ds,
            states[start * ds..end * ds].to_vec(),
            Actions::Continuous {
                dim: 1,
                values: days.iter().map(|r| r.release).collect(),
            },
            q,
            phi[start * q..end * q].to_vec(),
        )?;
        episodes.push(ep);
        years.push(year);
        start = end;
    }
    let dataset = Dataset::new(
        what,
        episodes,
        FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        STATE_NAMES.iter().map(|s| s.to_string()).collect(),
        years.iter().map(|y| y.to_string()).collect(),
        settings.gamma,
    )?;
    Ok(ComoDataset {
        dataset,
        state_scaler,
        feature_scaler,
        demand_max,
        years,
    })
}

//! Regime schedules: which intention (reward weights ω on the simplex, in the feature order
//! deficit, flood, drought) the simulated operator follows from which year on.
//!
//! JSON form (also written into `truth.json`):
//!
//! ```json
//! {"regimes": [{"start_year": 1946, "weights": [0.05, 0.70, 0.25]},
//!              {"start_year": 1950, "weights": [0.10, 0.81, 0.09]}]}
//! ```
//!
//! A regime lasts until the next one starts. Start years must increase strictly; weights must be
//! three finite numbers ≥ 0 summing to 1 (within 1e-6; they are then renormalised exactly).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Weights sum to 1 within this tolerance.
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-6;

/// One regime: from `start_year` on, the operator optimises ω · φ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Regime {
    /// First calendar year of the regime.
    pub start_year: i32,
    /// ω = (deficit, flood, drought) on the simplex.
    pub weights: [f64; 3],
}

/// An ordered list of regimes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    pub regimes: Vec<Regime>,
}

impl Schedule {
    /// The shipped history (the paper's five-regime result, Fig. 20 at k = 5): regimes starting in
    /// 1946, 1950, 1960, 1989 and 2003.
    pub fn paper() -> Self {
        let r = |start_year, weights| Regime {
            start_year,
            weights,
        };
        Schedule {
            regimes: vec![
                r(1946, [0.05, 0.70, 0.25]),
                r(1950, [0.10, 0.81, 0.09]),
                r(1960, [0.47, 0.33, 0.20]),
                r(1989, [0.00, 0.94, 0.06]),
                r(2003, [0.41, 0.00, 0.59]),
            ],
        }
    }

    /// Checks the schedule (`what` names its source in errors) and renormalises the weights.
    pub fn validated(mut self, what: &str) -> Result<Self> {
        if self.regimes.is_empty() {
            return Err(Error::input(
                what,
                "regimes",
                "the schedule has no regimes (expected at least one)",
            ));
        }
        for i in 0..self.regimes.len() {
            let loc = format!("regimes[{i}]");
            let r = &mut self.regimes[i];
            if let Some(w) = r.weights.iter().find(|w| !w.is_finite() || **w < 0.0) {
                return Err(Error::input(
                    what,
                    format!("{loc}.weights"),
                    format!("weight {w} is not a finite number ≥ 0"),
                ));
            }
            let sum: f64 = r.weights.iter().sum();
            if (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
                return Err(Error::input(
                    what,
                    format!("{loc}.weights"),
                    format!(
                        "weights {:?} sum to {sum}; expected 1 (the simplex)",
                        r.weights
                    ),
                ));
            }
            r.weights.iter_mut().for_each(|w| *w /= sum);
            if i > 0 && self.regimes[i].start_year <= self.regimes[i - 1].start_year {
                return Err(Error::input(
                    what,
                    format!("{loc}.start_year"),
                    format!(
                        "start year {} does not follow {} (expected strictly increasing start years)",
                        self.regimes[i].start_year,
                        self.regimes[i - 1].start_year
                    ),
                ));
            }
        }
        Ok(self)
    }

    /// Checks that the schedule covers the years `first..first + n_years` exactly from their
    /// start: the first regime starts in `first`, every regime starts within the history.
    pub fn check_covers(&self, what: &str, first: i32, n_years: usize) -> Result<()> {
        let last = first + n_years as i32 - 1;
        if self.regimes[0].start_year != first {
            return Err(Error::input(
                what,
                "regimes[0].start_year",
                format!(
                    "the first regime starts in {}; expected the history's first year {first}",
                    self.regimes[0].start_year
                ),
            ));
        }
        if let Some((i, r)) = self
            .regimes
            .iter()
            .enumerate()
            .find(|(_, r)| r.start_year > last)
        {
            return Err(Error::input(
                what,
                format!("regimes[{i}].start_year"),
                format!(
                    "start year {} is after the history's last year {last}",
                    r.start_year
                ),
            ));
        }
        Ok(())
    }

    /// Reads a schedule from a JSON file.
    pub fn read_json(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::io(format!("reading the schedule {}", path.display()), e))?;
        let s: Schedule = serde_json::from_str(&text).map_err(|e| {
            Error::input(
                path,
                format!("line {}, column {}", e.line(), e.column()),
                format!("not a schedule ({e}); expected {{\"regimes\": [{{\"start_year\": 1946, \"weights\": [wD, wF, wL]}}, …]}}"),
            )
        })?;
        s.validated(&path.display().to_string())
    }

    /// Parses a regime given as `YEAR:wD,wF,wL`; text of another form is an
    /// [`Error::Setting`] `regime`.
    pub fn parse_regime(text: &str) -> Result<Regime> {
        let bad = |detail: String| Error::setting("regime", text, detail);
        let expected = "YEAR:wD,wF,wL, e.g. 1946:0.05,0.70,0.25";
        let (year, weights) = text.split_once(':').ok_or_else(|| bad(expected.into()))?;
        let start_year = year
            .trim()
            .parse::<i32>()
            .map_err(|_| bad(format!("year '{year}' is not an integer; {expected}")))?;
        let w: Vec<f64> = weights
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad(format!("weights '{weights}' are not numbers; {expected}")))?;
        let weights: [f64; 3] = w
            .try_into()
            .map_err(|w: Vec<f64>| bad(format!("{} weights; {expected}", w.len())))?;
        Ok(Regime {
            start_year,
            weights,
        })
    }

    /// The index of the regime in force in `year`.
    pub fn regime_of(&self, year: i32) -> usize {
        self.regimes
            .iter()
            .rposition(|r| r.start_year <= year)
            .unwrap_or(0)
    }
}

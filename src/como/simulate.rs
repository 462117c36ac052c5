//! `simulate como`: a regime schedule → θ*(ω) per regime → a simulated history (the daily table)
//! and its ground truth (`truth.json`).
//!
//! 1. For every regime, θ*(ω) by policy-gradient ascent on training years ([`super::optimise`]),
//!    all regimes on the same training years (seed streams `TrainingInflow`, `TrainingOperator`).
//! 2. The history: one warm-up year under the first regime's operator (not written; it gives
//!    1 January of the first year a lake, yesterday's inflow and releases), then every year under
//!    the operator of its regime, on the inflows and decision noises of the streams
//!    `HistoryInflow` and `HistoryOperator`.
//!
//! Everything is a function of the seed and the settings: the same inputs give the same table and
//! truth bit for bit.

use serde::{Deserialize, Serialize};

use super::operator::{Operator, N_PARAMS};
use super::optimise::{initial_theta, optimise, OptimiserReport, OptimiserSettings, TrainingYears};
use super::schedule::Schedule;
use super::table::DailyTable;
use super::world::{record, Carry, World, DAYS};
use crate::base::rng::{Random, Stream};
use crate::error::{Error, Result};

/// Settings of a simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulationSettings {
    pub seed: u64,
    /// First calendar year of the history.
    pub start_year: i32,
    /// Number of years.
    pub years: usize,
    /// Decision noise σ of the operator (m³/s).
    pub sigma: f64,
    /// Operator optimisation settings.
    pub optimiser: OptimiserSettings,
}

impl SimulationSettings {
    /// Checks every setting is in range — years ≥ 1, σ finite and > 0, at least one training
    /// run and year per run: [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if self.years == 0 {
            return Err(Error::setting("years", self.years, "at least one year"));
        }
        if !(self.sigma > 0.0 && self.sigma.is_finite()) {
            return Err(Error::setting("sigma", self.sigma, "σ > 0"));
        }
        if self.optimiser.chains == 0 {
            return Err(Error::setting(
                "chains",
                0,
                "≥ 1 (the policy-gradient ascent needs at least one training year)",
            ));
        }
        if self.optimiser.years_per_chain == 0 {
            return Err(Error::setting(
                "years_per_chain",
                0,
                "≥ 1 (the policy-gradient ascent needs at least one training year)",
            ));
        }
        Ok(())
    }
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            seed: 1946,
            start_year: 1946,
            years: 65,
            sigma: 15.0,
            optimiser: OptimiserSettings::default(),
        }
    }
}

/// The ground truth of one regime.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegimeTruth {
    pub start_year: i32,
    /// Last year (inclusive) of the regime within the history.
    pub end_year: i32,
    /// ω = (deficit, flood, drought).
    pub weights: [f64; 3],
    /// θ*(ω) over x = [s̃; 1] (s̃ under [`World::scaling`]).
    pub theta: [f64; N_PARAMS],
    pub sigma: f64,
    /// The policy-gradient ascent: iterations, final gradient norm and standard error.
    pub optimisation: OptimiserReport,
    /// Fraction of the regime's history days on which the release function bound.
    pub bound_fraction: f64,
}

/// Mean, standard deviation (ddof 1), min and max of one column.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ColumnStats {
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

impl ColumnStats {
    /// The statistics of `x` (nonempty).
    pub fn of(x: impl Iterator<Item = f64> + Clone) -> Self {
        let n = x.clone().count() as f64;
        let mean = x.clone().sum::<f64>() / n;
        let var = x.clone().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0).max(1.0);
        ColumnStats {
            mean,
            std: var.sqrt(),
            min: x.clone().fold(f64::INFINITY, f64::min),
            max: x.fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// The daily statistics of a history, to compare with the real 1946–2010 record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    pub level: ColumnStats,
    pub release: ColumnStats,
    pub inflow: ColumnStats,
    pub demand: ColumnStats,
    /// Mean level of each calendar month (January first).
    pub monthly_level: Vec<f64>,
    /// Fraction of all days on which the release function bound.
    pub bound_fraction: f64,
}

impl Calibration {
    /// The statistics of `table`; `bound_fraction` as given.
    pub fn of(table: &DailyTable, bound_fraction: f64) -> Self {
        let rows = table.rows();
        let mut sum = [0.0; 12];
        let mut count = [0.0; 12];
        for r in rows {
            sum[r.month as usize - 1] += r.level;
            count[r.month as usize - 1] += 1.0;
        }
        Calibration {
            level: ColumnStats::of(rows.iter().map(|r| r.level)),
            release: ColumnStats::of(rows.iter().map(|r| r.release)),
            inflow: ColumnStats::of(rows.iter().map(|r| r.inflow)),
            demand: ColumnStats::of(rows.iter().map(|r| r.demand)),
            monthly_level: sum
                .iter()
                .zip(&count)
                .map(|(s, c)| if *c > 0.0 { s / c } else { f64::NAN })
                .collect(),
            bound_fraction,
        }
    }
}

/// `truth.json`: everything needed to reproduce and judge the history.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub seed: u64,
    pub start_year: i32,
    pub years: usize,
    pub schedule: Schedule,
    pub regimes: Vec<RegimeTruth>,
    pub feature_names: Vec<String>,
    /// The history's daily statistics.
    pub calibration: Calibration,
    pub settings: SimulationSettings,
    pub world: World,
}

/// A simulated history and its truth.
#[derive(Clone, Debug)]
pub struct Simulation {
    pub table: DailyTable,
    pub truth: Truth,
}

/// θ*(ω) for every regime of `schedule`, on training years of `settings.seed`; `progress` is
/// called after each regime.
pub fn optimise_regimes(
    world: &World,
    schedule: &Schedule,
    settings: &SimulationSettings,
    mut progress: impl FnMut(usize, &OptimiserReport),
) -> Result<Vec<(Operator, OptimiserReport)>> {
    let years = TrainingYears::draw(world, &settings.optimiser, settings.seed);
    let check = TrainingYears::draw_check(world, &settings.optimiser, settings.seed);
    let mut out = Vec::new();
    for (i, r) in schedule.regimes.iter().enumerate() {
        let start = Operator {
            theta: initial_theta(),
            sigma: settings.sigma,
        };
        let (op, report) = optimise(
            world,
            &r.weights,
            start,
            &years,
            &check,
            &settings.optimiser,
        )?;
        progress(i, &report);
        out.push((op, report));
    }
    Ok(out)
}

/// Simulates the history of `schedule` under the given operators (one per regime).
pub fn simulate_history(
    world: &World,
    schedule: &Schedule,
    operators: &[Operator],
    settings: &SimulationSettings,
) -> Result<(DailyTable, Vec<f64>)> {
    let n = settings.years;
    let mut rq = Random::new(settings.seed, Stream::HistoryInflow);
    let inflow = world.inflow.generate(n + 1, &mut rq);
    let mut rn = Random::new(settings.seed, Stream::HistoryOperator);
    let noise: Vec<f64> = (0..(n + 1) * DAYS).map(|_| rn.normal()).collect();
    let d_max = world.demand_max();
    let mut carry = Carry::calm(0.4, inflow[0]);
    world.run_year(
        &operators[0],
        &inflow[..DAYS],
        &noise[..DAYS],
        &mut carry,
        d_max,
        |_| {},
    );
    let mut rows = Vec::with_capacity(n * DAYS);
    let mut bound = vec![0usize; operators.len()];
    let mut days = vec![0usize; operators.len()];
    for y in 0..n {
        let year = settings.start_year + y as i32;
        let k = schedule.regime_of(year);
        let r = (y + 1) * DAYS..(y + 2) * DAYS;
        world.run_year(
            &operators[k],
            &inflow[r.clone()],
            &noise[r],
            &mut carry,
            d_max,
            |d| {
                rows.push(record(year, d));
                bound[k] += d.bound as usize;
                days[k] += 1;
            },
        );
    }
    let table = DailyTable::new("simulated history", rows)?;
    let frac = bound
        .iter()
        .zip(&days)
        .map(|(&b, &d)| if d > 0 { b as f64 / d as f64 } else { 0.0 })
        .collect();
    Ok((table, frac))
}

/// The whole simulation: θ*(ω) per regime, then the history.
pub fn simulate(
    schedule: &Schedule,
    settings: &SimulationSettings,
    progress: impl FnMut(usize, &OptimiserReport),
) -> Result<Simulation> {
    settings.validate()?;
    schedule.check_covers("schedule", settings.start_year, settings.years)?;
    let world = World::default();
    let optimised = optimise_regimes(&world, schedule, settings, progress)?;
    let operators: Vec<Operator> = optimised.iter().map(|(op, _)| op.clone()).collect();
    let (table, bound) = simulate_history(&world, schedule, &operators, settings)?;
    let days: Vec<f64> = schedule
        .regimes
        .iter()
        .enumerate()
        .map(|(i, _)| {
            table
                .rows()
                .iter()
                .filter(|r| schedule.regime_of(r.year) == i)
                .count() as f64
        })
        .collect();
    let all_bound = bound.iter().zip(&days).map(|(b, d)| b * d).sum::<f64>()
        / days.iter().sum::<f64>().max(1.0);
    let calibration = Calibration::of(&table, all_bound);
    let last_year = settings.start_year + settings.years as i32 - 1;
    let regimes = schedule
        .regimes
        .iter()
        .enumerate()
        .zip(optimised)
        .map(|((i, r), (op, report))| RegimeTruth {
            start_year: r.start_year,
            end_year: schedule
                .regimes
                .get(i + 1)
                .map_or(last_year, |n| n.start_year - 1),
            weights: r.weights,
            theta: op.theta,
            sigma: op.sigma,
            optimisation: report,
            bound_fraction: bound[i],
        })
        .collect();
    let truth = Truth {
        seed: settings.seed,
        start_year: settings.start_year,
        years: settings.years,
        schedule: schedule.clone(),
        regimes,
        feature_names: super::features::FEATURE_NAMES
            .iter()
            .map(|s| s.to_string())
            .collect(),
        calibration,
        settings: settings.clone(),
        world,
    };
    Ok(Simulation { table, truth })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setting_name(s: &SimulationSettings) -> String {
        match s.validate().unwrap_err() {
            Error::Setting { name, .. } => name,
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }

    #[test]
    fn simulation_settings_out_of_range_are_setting_errors() {
        assert!(SimulationSettings::default().validate().is_ok());
        let mut s = SimulationSettings {
            years: 0,
            ..SimulationSettings::default()
        };
        assert_eq!(setting_name(&s), "years");
        s = SimulationSettings {
            sigma: 0.0,
            ..SimulationSettings::default()
        };
        assert_eq!(setting_name(&s), "sigma");
        s = SimulationSettings::default();
        s.optimiser.chains = 0;
        assert_eq!(setting_name(&s), "chains");
        s = SimulationSettings::default();
        s.optimiser.years_per_chain = 0;
        assert_eq!(setting_name(&s), "years_per_chain");
        // The entry point checks before any work.
        let e = simulate(
            &Schedule::paper(),
            &SimulationSettings {
                years: 0,
                ..SimulationSettings::default()
            },
            |_, _| {},
        )
        .unwrap_err();
        assert!(
            matches!(e, Error::Setting { ref name, .. } if name == "years"),
            "{e:?}"
        );
        // A regime that does not parse names the `regime` setting.
        match Schedule::parse_regime("1946:0.5").unwrap_err() {
            Error::Setting { name, value, .. } => {
                assert_eq!((name.as_str(), value.as_str()), ("regime", "1946:0.5"))
            }
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }
}

//! Data-quality checks on the kept water years. None of them changes the data: each finding
//! is a [`Warning`] naming the file, the water year and the dates (`strict` turns them into an
//! error). The thresholds are in [`ResopsSettings`]; docs/reservoirs.md gives the reasons.
//!
//! | check | finding |
//! |---|---|
//! | capacity | storage above the GRanD capacity on some days of a year; or the whole record's largest storage below `scale_share` of it (a storage in other units) |
//! | mass balance | ε_y = (S_end − S_start) − 0.0864 Σ (I_t − O_t) MCM larger than `mass_balance_share` of the year's gross flow volume 0.0864 Σ max(I_t, O_t) |
//! | scale change | storage changing by a factor ≥ 2 from one day to the next (both above 1% of the record's largest storage, by more than 5% of it, and less than half of the change explained by the day's inflow − outflow); or a year's median storage ≥ 10× (or ≤ 1/10) the previous kept year's, or its mean outflow ≥ 30× (≤ 1/30) |
//! | flat sensor | the same storage, or the same non-zero inflow or outflow, on `flat_days` or more consecutive days |
//! | negative flow | inflow or outflow below 0 on some days (kept unchanged) |

use super::record::{date_text, Variable};
use super::years::WaterYear;
use super::{ResopsSettings, Warning, WarningKind};

/// m³/s over one day, in MCM.
pub const MCM_PER_CMS_DAY: f64 = 86_400.0 / 1e6;

/// Mass-balance residual of a water year: (ε_y in MCM, gross volume in MCM).
pub fn mass_balance(y: &WaterYear) -> (f64, f64) {
    let n = y.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    // Storage is the day's value after that day's flows: S_t = S_{t−1} + 0.0864 (I_t − O_t).
    let (s0, from) = match y.day_before {
        Some([s, _, _]) => (s, 0),
        None => (y.storage[0], 1),
    };
    let net: f64 = (from..n).map(|t| y.inflow[t] - y.outflow[t]).sum();
    let gross: f64 = (from..n)
        .map(|t| y.inflow[t].max(y.outflow[t]).max(0.0))
        .sum();
    (
        (y.storage[n - 1] - s0) - MCM_PER_CMS_DAY * net,
        MCM_PER_CMS_DAY * gross,
    )
}

/// Every check on the kept years; `capacity` is the GRanD capacity (MCM) when known.
pub fn check(
    file: &str,
    years: &[WaterYear],
    capacity: Option<f64>,
    settings: &ResopsSettings,
    warnings: &mut Vec<Warning>,
) {
    if years.is_empty() || years.iter().any(WaterYear::is_empty) {
        return;
    }
    let s_max = years
        .iter()
        .flat_map(|y| y.storage.iter().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    if let Some(c) = capacity.filter(|&c| c > 0.0) {
        if s_max < settings.scale_share * c {
            let (a, b) = (years[0].first_day, last_day(&years[years.len() - 1]));
            warnings.push(Warning::new(
                file,
                WarningKind::ScaleChange,
                None,
                (a, b),
                format!(
                    "the largest storage of the kept years, {s_max:.3} MCM, is {:.2}% of the \
                     GRanD capacity {c} MCM: the storage is probably not in MCM; kept (the state \
                     uses storage / its record maximum)",
                    100.0 * s_max / c
                ),
            ));
        }
    }
    let mut previous: Option<&WaterYear> = None;
    for y in years {
        let dates = (y.first_day, last_day(y));
        let mut push = |kind, detail: String| {
            warnings.push(Warning::new(file, kind, Some(y.year), dates, detail));
        };
        if let Some(c) = capacity.filter(|&c| c > 0.0) {
            let above: Vec<usize> = (0..y.len()).filter(|&t| y.storage[t] > c).collect();
            if let Some(&t) = above
                .iter()
                .max_by(|&&a, &&b| y.storage[a].total_cmp(&y.storage[b]))
            {
                push(
                    WarningKind::AboveCapacity,
                    format!(
                        "storage above the GRanD capacity {c} MCM on {} days (largest {:.3} MCM \
                         on {}); kept",
                        above.len(),
                        y.storage[t],
                        date_text(y.first_day + t as i64)
                    ),
                );
            }
        }
        let (eps, gross) = mass_balance(y);
        if gross > 0.0 && eps.abs() > settings.mass_balance_share * gross {
            push(
                WarningKind::MassBalance,
                format!(
                    "storage change minus inflow − outflow is {eps:.1} MCM, {:.0}% of the year's \
                     gross flow volume {gross:.1} MCM (above {:.0}%: evaporation, seepage, \
                     unmetered diversions or a unit error); kept",
                    100.0 * eps.abs() / gross,
                    100.0 * settings.mass_balance_share
                ),
            );
        }
        // Day-to-day storage jumps.
        let floor = 0.01 * s_max;
        let mut jumps = Vec::new();
        for t in 1..y.len() {
            let (a, b) = (y.storage[t - 1], y.storage[t]);
            let unexplained = (b - a - MCM_PER_CMS_DAY * (y.inflow[t] - y.outflow[t])).abs();
            if a > floor
                && b > floor
                && (b / a >= 2.0 || a / b >= 2.0)
                && (b - a).abs() > 0.05 * s_max
                && unexplained > 0.5 * (b - a).abs()
            {
                jumps.push(format!(
                    "{} ({a:.3} → {b:.3} MCM)",
                    date_text(y.first_day + t as i64)
                ));
            }
        }
        if !jumps.is_empty() {
            push(
                WarningKind::ScaleChange,
                format!(
                    "storage changes by a factor ≥ 2 in one day on {} days: {}; kept",
                    jumps.len(),
                    first_few(&jumps)
                ),
            );
        }
        if let Some(p) = previous {
            let (m0, m1) = (median(&p.storage), median(&y.storage));
            if m0 > 0.0 && m1 > 0.0 && (m1 / m0 >= 10.0 || m0 / m1 >= 10.0) {
                push(
                    WarningKind::ScaleChange,
                    format!(
                        "median storage {m1:.3} MCM against {m0:.3} MCM in WY {} (×{:.3}): a \
                         unit change?; kept",
                        p.year,
                        m1 / m0
                    ),
                );
            }
            let (o0, o1) = (mean(&p.outflow), mean(&y.outflow));
            if o0 > 0.0 && o1 > 0.0 && (o1 / o0 >= 30.0 || o0 / o1 >= 30.0) {
                push(
                    WarningKind::ScaleChange,
                    format!(
                        "mean outflow {o1:.3} m³/s against {o0:.3} m³/s in WY {} (×{:.3}): a \
                         unit change?; kept",
                        p.year,
                        o1 / o0
                    ),
                );
            }
        }
        for v in Variable::ALL {
            let x = y.series(v);
            let mut t = 0;
            while t < x.len() {
                let mut u = t + 1;
                while u < x.len() && x[u] == x[t] {
                    u += 1;
                }
                let zero_flow = v != Variable::Storage && x[t] == 0.0;
                if u - t >= settings.flat_days && !zero_flow {
                    push(
                        WarningKind::FlatSensor,
                        format!(
                            "{} is {} on {} consecutive days ({}..{}): a stuck sensor or a \
                             filled record?; kept",
                            v.name(),
                            x[t],
                            u - t,
                            date_text(y.first_day + t as i64),
                            date_text(y.first_day + u as i64 - 1)
                        ),
                    );
                }
                t = u;
            }
        }
        for v in [Variable::Inflow, Variable::Outflow] {
            let x = y.series(v);
            let negative = x.iter().filter(|&&q| q < 0.0).count();
            if negative > 0 {
                let min = x.iter().copied().fold(f64::INFINITY, f64::min);
                push(
                    WarningKind::NegativeFlow,
                    format!(
                        "{} is negative on {negative} days (lowest {min:.3} m³/s){}; kept \
                         unchanged",
                        v.name(),
                        if v == Variable::Inflow {
                            " — a net inflow back-computed from storage"
                        } else {
                            ""
                        }
                    ),
                );
            }
        }
        previous = Some(y);
    }
}

fn last_day(y: &WaterYear) -> i64 {
    y.first_day + y.len() as i64 - 1
}

fn first_few(items: &[String]) -> String {
    if items.len() <= 3 {
        items.join(", ")
    } else {
        format!("{}, … ({} more)", items[..3].join(", "), items.len() - 3)
    }
}

/// The median of `x` (not empty).
pub fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    crate::base::stats::quantile(&v, 0.5)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

//! Cutting a [`DailySeries`] into water years, the episodes: WY y runs from 1 October of y − 1 to
//! 30 September of y and is labelled `y` (the year it ends in).
//!
//! A day is *missing* when its storage, inflow or outflow is missing (days outside the record
//! count as missing); inflows reconstructed by mass balance ([`super::reconstruct`]) count as
//! known, and each year's reconstructed days are counted in its own warning. For each water
//! year:
//!
//! 1. more than `max_missing_share` of its days missing → the year is left out;
//! 2. otherwise no run of missing values of a series may have more than `max_gap_days` days
//!    inside the year (or the year is left out);
//! 3. a run of at most `max_gap_days` days in all, with a known value on both sides (the
//!    neighbours may lie in the adjacent water years), is filled by linear interpolation
//!    between those two values;
//! 4. a run that goes on beyond the year for longer than that, or to the record's edge, has
//!    its (at most `max_gap_days`) days in the year filled with the nearest known value inside
//!    the year (the year's first or last known value).
//!
//! Every left-out year (with the days each series lacks), every filled run and every year with
//! reconstructed inflows is a [`Warning`] naming the file, the year, the dates and what was
//! done.

use super::record::{date_text, day_number, DailySeries, Variable};
use super::{ResopsSettings, Warning, WarningKind};

/// One kept water year: complete daily series (gaps filled).
#[derive(Clone, Debug, PartialEq)]
pub struct WaterYear {
    /// The label year y (the WY ends on 30 September of y).
    pub year: i32,
    /// The day number of 1 October of y − 1.
    pub first_day: i64,
    /// Storage (MCM), one per day.
    pub storage: Vec<f64>,
    /// Inflow (m³/s), one per day.
    pub inflow: Vec<f64>,
    /// Outflow (m³/s), one per day.
    pub outflow: Vec<f64>,
    /// Storage, inflow and outflow of the day before the year (30 September of y − 1) when the
    /// record has all three; the first day's own values stand in otherwise.
    pub day_before: Option<[f64; 3]>,
    /// Days of the year whose inflow was reconstructed by mass balance.
    pub reconstructed_inflow_days: usize,
    /// Days of the year whose release was reconstructed by mass balance.
    pub reconstructed_outflow_days: usize,
}

impl WaterYear {
    /// Number of days (365 or 366).
    pub fn len(&self) -> usize {
        self.storage.len()
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        self.storage.is_empty()
    }

    /// The series of `v`.
    pub fn series(&self, v: Variable) -> &[f64] {
        match v {
            Variable::Storage => &self.storage,
            Variable::Inflow => &self.inflow,
            Variable::Outflow => &self.outflow,
        }
    }
}

/// The kept water years and the labels of those left out, with their warnings.
pub fn water_years(
    file: &str,
    record: &DailySeries,
    settings: &ResopsSettings,
    warnings: &mut Vec<Warning>,
) -> (Vec<WaterYear>, Vec<i32>) {
    let first_wy = super::record::water_year(record.first_day);
    let last_wy = super::record::water_year(record.last_day());
    let mut kept = Vec::new();
    let mut left_out = Vec::new();
    for y in first_wy..=last_wy {
        let start = day_number(y - 1, 10, 1);
        let end = day_number(y, 9, 30);
        let n = (end - start + 1) as usize;
        let missing = (start..=end)
            .filter(|&d| Variable::ALL.iter().any(|&v| record.at(v, d).is_none()))
            .count();
        let dates = (start, end);
        let flagged = |flags: &[bool]| -> Vec<i64> {
            (start..=end)
                .filter(|&d| {
                    usize::try_from(d - record.first_day)
                        .ok()
                        .and_then(|i| flags.get(i))
                        .copied()
                        .unwrap_or(false)
                })
                .collect()
        };
        let reconstructed = flagged(&record.inflow_reconstructed);
        let reconstructed_out = flagged(&record.outflow_reconstructed);
        if missing as f64 > settings.max_missing_share * n as f64 {
            let edge = if start < record.first_day {
                format!(" (the record starts on {})", date_text(record.first_day))
            } else if end > record.last_day() {
                format!(" (the record ends on {})", date_text(record.last_day()))
            } else {
                String::new()
            };
            warnings.push(Warning::new(
                file,
                WarningKind::YearLeftOut,
                Some(y),
                dates,
                format!(
                    "{missing} of {n} days lack storage, inflow or outflow{edge}, more than {:.0}% \
                     (days missing: {}{}); left out",
                    100.0 * settings.max_missing_share,
                    Variable::ALL
                        .iter()
                        .map(|&v| {
                            let m = (start..=end).filter(|&d| record.at(v, d).is_none()).count();
                            format!("{} {m}", v.name())
                        })
                        .collect::<Vec<_>>()
                        .join(", "),
                    if reconstructed.is_empty() && reconstructed_out.is_empty() {
                        String::new()
                    } else {
                        format!(
                            ", after {} inflows and {} releases were reconstructed by mass \
                             balance",
                            reconstructed.len(),
                            reconstructed_out.len()
                        )
                    }
                ),
            ));
            left_out.push(y);
            continue;
        }
        let mut filled: [Vec<f64>; 3] = Default::default();
        let mut repairs: Vec<String> = Vec::new();
        let mut refusal: Option<String> = None;
        'vars: for (k, &v) in Variable::ALL.iter().enumerate() {
            let mut d = start;
            while d <= end {
                if let Some(x) = record.at(v, d) {
                    filled[k].push(x);
                    d += 1;
                    continue;
                }
                // A run of missing values of `v` from `d`: find its ends, inside or beyond the year.
                let mut a = d;
                while a > record.first_day && record.at(v, a - 1).is_none() {
                    a -= 1;
                }
                let mut b = d;
                while b < record.last_day() && record.at(v, b + 1).is_none() {
                    b += 1;
                }
                let len = b - a + 1;
                // The part of the run inside this water year (d is its first day).
                let stop = b.min(end);
                let inside = stop - d + 1;
                if inside > settings.max_gap_days as i64 {
                    refusal = Some(format!(
                        "{} is missing for {inside} days within the year ({}..{}), more than the \
                         {} days that are filled; left out",
                        v.name(),
                        date_text(d),
                        date_text(stop),
                        settings.max_gap_days
                    ));
                    break 'vars;
                }
                match (record.at(v, a - 1), record.at(v, b + 1)) {
                    (Some(x0), Some(x1)) if len <= settings.max_gap_days as i64 => {
                        for day in d..=stop {
                            let w = (day - a + 1) as f64 / (len + 1) as f64;
                            filled[k].push(x0 + w * (x1 - x0));
                        }
                        repairs.push(format!(
                            "{} {}..{} ({len} d, linear)",
                            v.name(),
                            date_text(a),
                            date_text(b)
                        ));
                    }
                    _ => {
                        // The run goes on beyond the year (longer than the filled gaps, or to
                        // the record's edge): its days in the year take the nearest known
                        // value inside the year.
                        let nearest = if d > start { d - 1 } else { stop + 1 };
                        let Some(x) = record.at(v, nearest) else {
                            refusal = Some(format!(
                                "{} is missing {}..{} with no known value in the year; left out",
                                v.name(),
                                date_text(d),
                                date_text(stop)
                            ));
                            break 'vars;
                        };
                        filled[k].extend(std::iter::repeat_n(x, inside as usize));
                        repairs.push(format!(
                            "{} {}..{} ({inside} d, the value of {}: the gap {}..{} goes on \
                             beyond the year)",
                            v.name(),
                            date_text(d),
                            date_text(stop),
                            date_text(nearest),
                            date_text(a),
                            date_text(b)
                        ));
                    }
                }
                d = stop + 1;
            }
        }
        if let Some(why) = refusal {
            warnings.push(Warning::new(
                file,
                WarningKind::YearLeftOut,
                Some(y),
                dates,
                why,
            ));
            left_out.push(y);
            continue;
        }
        if !repairs.is_empty() {
            warnings.push(Warning::new(
                file,
                WarningKind::GapFilled,
                Some(y),
                dates,
                format!(
                    "filled by linear interpolation between the known neighbours: {}",
                    repairs.join(", ")
                ),
            ));
        }
        for (days, v, kind, formula) in [
            (
                &reconstructed,
                Variable::Inflow,
                WarningKind::InflowReconstructed,
                "ΔS/0.0864 + outflow + evaporation",
            ),
            (
                &reconstructed_out,
                Variable::Outflow,
                WarningKind::OutflowReconstructed,
                "inflow − ΔS/0.0864 − evaporation",
            ),
        ] {
            let (Some(&a), Some(&b)) = (days.first(), days.last()) else {
                continue;
            };
            let zero = days
                .iter()
                .filter(|&&d| record.at(v, d) == Some(0.0))
                .count();
            warnings.push(Warning::new(
                file,
                kind,
                Some(y),
                (a, b),
                format!(
                    "{} reconstructed by mass balance ({formula}) on {} of {n} days between {} \
                     and {}{}",
                    v.name(),
                    days.len(),
                    date_text(a),
                    date_text(b),
                    if zero > 0 {
                        format!("; {zero} of them had a balance ≤ 0 and were set to 0")
                    } else {
                        String::new()
                    }
                ),
            ));
        }
        let before = start - 1;
        let day_before = match (
            record.at(Variable::Storage, before),
            record.at(Variable::Inflow, before),
            record.at(Variable::Outflow, before),
        ) {
            (Some(s), Some(i), Some(o)) => Some([s, i, o]),
            _ => None,
        };
        let [storage, inflow, outflow] = filled;
        kept.push(WaterYear {
            year: y,
            first_day: start,
            storage,
            inflow,
            outflow,
            day_before,
            reconstructed_inflow_days: reconstructed.len(),
            reconstructed_outflow_days: reconstructed_out.len(),
        });
    }
    (kept, left_out)
}

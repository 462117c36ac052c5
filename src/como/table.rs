//! The daily table of a lake: one row per day with the level, release, inflow and demand, in the
//! layout of the authors' raw Lake Como file, plus its CSV reader and writer and the merge of
//! 29 February into 1 March.
//!
//! CSV layout (header required, columns found by name, extra columns ignored):
//!
//! ```text
//! year,month,day,level,release,inflow,demand
//! 1946,1,1,0.4012,131.204,97.552,88.231
//! ```
//!
//! | column | unit | meaning |
//! |---|---|---|
//! | `year`, `month`, `day` | | the calendar day t (Gregorian) |
//! | `level` | m | lake level h_t at the start of day t (the storage S_t is known then) |
//! | `release` | m³/s | mean release r_t over day t |
//! | `inflow` | m³/s | mean (net) inflow q_t over day t |
//! | `demand` | m³/s | downstream water demand d_t of day t |
//!
//! With this convention the mass balance of day t is S_{t+1} = S_t + 86400 (q_t − r_t): the row of
//! day t carries the paper's q_{t+1} and r_{t+1} (eq. 15), the flows of the interval [t, t+1).
//!
//! A table must cover whole calendar years (1 January of its first year to 31 December of its last),
//! every day exactly once and in order; 29 February may be absent (a 365-day table, as written by
//! the simulator and by [`DailyTable::merge_leap_days`]). Levels and inflows may be any finite number (a net inflow
//! can be negative); releases and demands must be ≥ 0.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};

/// The column names of the CSV layout, in the order they are written.
pub const COLUMNS: [&str; 7] = [
    "year", "month", "day", "level", "release", "inflow", "demand",
];

/// One day of the table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DailyRecord {
    pub year: i32,
    pub month: u32,
    pub day: u32,
    /// Level h_t at the start of the day (m).
    pub level: f64,
    /// Release r_t over the day (m³/s).
    pub release: f64,
    /// Net inflow q_t over the day (m³/s).
    pub inflow: f64,
    /// Demand d_t (m³/s).
    pub demand: f64,
}

/// How numbers are written to CSV.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CsvPrecision {
    /// The shortest text that reads back to the same f64 (exact round trip).
    Exact,
    /// Fixed decimals: `level` with `level_decimals`, flows and demand with `flow_decimals`.
    Fixed {
        level_decimals: usize,
        flow_decimals: usize,
    },
}

impl Default for CsvPrecision {
    /// 0.1 mm for the level and 0.001 m³/s for the flows: a mass-balance error below 0.17 m³/s a
    /// day on a 145 km² lake, and about 37 bytes a row.
    fn default() -> Self {
        CsvPrecision::Fixed {
            level_decimals: 4,
            flow_decimals: 3,
        }
    }
}

/// A daily table of whole calendar years, days in order.
#[derive(Clone, Debug, PartialEq)]
pub struct DailyTable {
    rows: Vec<DailyRecord>,
}

/// True for Gregorian leap years.
pub fn is_leap(year: i32) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

/// Number of days of `month` (1–12) in `year`.
pub fn days_in_month(year: i32, month: u32) -> u32 {
    match month {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap(year) => 29,
        _ => 28,
    }
}

/// The calendar day after (year, month, day).
pub fn next_day(year: i32, month: u32, day: u32) -> (i32, u32, u32) {
    if day < days_in_month(year, month) {
        (year, month, day + 1)
    } else if month < 12 {
        (year, month + 1, 1)
    } else {
        (year + 1, 1, 1)
    }
}

fn date(y: i32, m: u32, d: u32) -> String {
    format!("{y:04}-{m:02}-{d:02}")
}

impl DailyTable {
    /// Builds a table from rows, checking the calendar (whole years, consecutive days) and the
    /// values (finite; release and demand ≥ 0). `what` names the source in errors; locations are
    /// given as `row N` (0-based position in `rows`).
    pub fn new(what: &str, rows: Vec<DailyRecord>) -> Result<Self> {
        let locations: Vec<String> = (0..rows.len()).map(|i| format!("row {i}")).collect();
        check_rows(Path::new(what), &rows, &locations)?;
        Ok(DailyTable { rows })
    }

    /// The rows, one per day in order.
    pub fn rows(&self) -> &[DailyRecord] {
        &self.rows
    }

    /// Number of days.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Always false: a table holds at least one whole year.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The calendar years covered, in order.
    pub fn years(&self) -> Vec<i32> {
        let (first, last) = (self.rows[0].year, self.rows[self.rows.len() - 1].year);
        (first..=last).collect()
    }

    /// True when no row is a 29 February (every year has 365 days).
    pub fn is_365_day(&self) -> bool {
        !self.rows.iter().any(|r| r.month == 2 && r.day == 29)
    }

    /// The rows of each year, in order.
    pub fn year_slices(&self) -> Vec<(i32, &[DailyRecord])> {
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..=self.rows.len() {
            if i == self.rows.len() || self.rows[i].year != self.rows[start].year {
                out.push((self.rows[start].year, &self.rows[start..i]));
                start = i;
            }
        }
        out
    }

    /// Merges every 29 February into the following 1 March, so that each year has 365 days:
    ///
    /// r'(1 Mar) = (r(29 Feb) + r(1 Mar)) / 2,
    /// q'(1 Mar) = q(29 Feb) + q(1 Mar) − r'(1 Mar),
    ///
    /// hence q' − r' = (q − r)(29 Feb) + (q − r)(1 Mar): the merged day carries the net inflow of
    /// both days. Its level is the level at the start of 29 February, so the mass balance closes on
    /// every row: S(28 Feb) → S(29 Feb) by 28 February's flows, S(29 Feb) → S(2 Mar) by the merged
    /// day's. Its demand is 1 March's. The release stays ≥ 0; the merged inflow may be below
    /// either day's (it is a net inflow).
    pub fn merge_leap_days(&self) -> DailyTable {
        let mut rows = Vec::with_capacity(self.rows.len());
        let mut i = 0;
        while i < self.rows.len() {
            let r = self.rows[i];
            if r.month == 2 && r.day == 29 {
                // A table of whole years always has the 1 March after a 29 February.
                let m = self.rows[i + 1];
                let release = 0.5 * (r.release + m.release);
                rows.push(DailyRecord {
                    level: r.level,
                    release,
                    inflow: r.inflow + m.inflow - release,
                    ..m
                });
                i += 2;
            } else {
                rows.push(r);
                i += 1;
            }
        }
        DailyTable { rows }
    }

    /// Reads a table from a CSV file (layout in the module docs). Errors name the file, the line
    /// (the header is line 1), the column and what was expected.
    pub fn read_csv(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::io(format!("reading the daily table {}", path.display()), e))?;
        Self::parse_csv(path, &text)
    }

    /// Parses CSV text; `path` names the source in errors.
    pub fn parse_csv(path: &Path, text: &str) -> Result<Self> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = reader
            .headers()
            .map_err(|e| Error::input(path, "line 1", format!("unreadable header: {e}")))?
            .clone();
        let mut index = [0usize; 7];
        for (k, name) in COLUMNS.iter().enumerate() {
            let found: Vec<usize> = header
                .iter()
                .enumerate()
                .filter(|(_, h)| h.eq_ignore_ascii_case(name))
                .map(|(i, _)| i)
                .collect();
            match found.as_slice() {
                [i] => index[k] = *i,
                [] => {
                    return Err(Error::input(
                        path,
                        "line 1",
                        format!(
                            "the header has no column '{name}' (expected the columns {})",
                            COLUMNS.join(",")
                        ),
                    ))
                }
                _ => {
                    return Err(Error::input(
                        path,
                        "line 1",
                        format!("the header has the column '{name}' {} times", found.len()),
                    ))
                }
            }
        }
        let mut rows = Vec::new();
        let mut locations = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map(|p| p.line()).unwrap_or(0);
                Error::input(
                    path,
                    format!("line {line}"),
                    format!("malformed CSV record: {e}"),
                )
            })?;
            let line = record.position().map(|p| p.line()).unwrap_or(0);
            let field = |k: usize| record.get(index[k]).unwrap_or("");
            let int = |k: usize, lo: i64, hi: i64| -> Result<i64> {
                let s = field(k);
                match s.parse::<i64>() {
                    Ok(v) if (lo..=hi).contains(&v) => Ok(v),
                    Ok(v) => Err(Error::input(
                        path,
                        format!("line {line}, column '{}'", COLUMNS[k]),
                        format!("{v} is outside {lo}..={hi}"),
                    )),
                    Err(_) => Err(Error::input(
                        path,
                        format!("line {line}, column '{}'", COLUMNS[k]),
                        format!("expected an integer, found '{s}'"),
                    )),
                }
            };
            let num = |k: usize| -> Result<f64> {
                let s = field(k);
                match s.parse::<f64>() {
                    Ok(v) => Ok(v),
                    Err(_) => Err(Error::input(
                        path,
                        format!("line {line}, column '{}'", COLUMNS[k]),
                        format!("expected a number, found '{s}'"),
                    )),
                }
            };
            let year = int(0, -9999, 9999)? as i32;
            let month = int(1, 1, 12)? as u32;
            let day = int(2, 1, 31)? as u32;
            if day > days_in_month(year, month) {
                return Err(Error::input(
                    path,
                    format!("line {line}, column 'day'"),
                    format!(
                        "{} does not exist ({year}-{month:02} has {} days)",
                        date(year, month, day),
                        days_in_month(year, month)
                    ),
                ));
            }
            rows.push(DailyRecord {
                year,
                month,
                day,
                level: num(3)?,
                release: num(4)?,
                inflow: num(5)?,
                demand: num(6)?,
            });
            locations.push(format!("line {line}"));
        }
        check_rows(path, &rows, &locations)?;
        Ok(DailyTable { rows })
    }

    /// The table as CSV text (header and one line per day).
    pub fn to_csv_string(&self, precision: CsvPrecision) -> String {
        let mut out = String::with_capacity(40 * (self.rows.len() + 1));
        out.push_str(&COLUMNS.join(","));
        out.push('\n');
        for r in &self.rows {
            // Writing to a String cannot fail.
            let _ = match precision {
                CsvPrecision::Exact => writeln!(
                    out,
                    "{},{},{},{},{},{},{}",
                    r.year, r.month, r.day, r.level, r.release, r.inflow, r.demand
                ),
                CsvPrecision::Fixed {
                    level_decimals: l,
                    flow_decimals: f,
                } => writeln!(
                    out,
                    "{},{},{},{:.l$},{:.f$},{:.f$},{:.f$}",
                    r.year,
                    r.month,
                    r.day,
                    zero_sign(r.level, l),
                    zero_sign(r.release, f),
                    zero_sign(r.inflow, f),
                    zero_sign(r.demand, f)
                ),
            };
        }
        out
    }

    /// Writes the table to a CSV file.
    pub fn write_csv(&self, path: impl AsRef<Path>, precision: CsvPrecision) -> Result<()> {
        let path = path.as_ref();
        std::fs::write(path, self.to_csv_string(precision))
            .map_err(|e| Error::io(format!("writing the daily table {}", path.display()), e))
    }
}

/// Avoids writing "-0.000" for tiny negative numbers that round to zero.
fn zero_sign(x: f64, decimals: usize) -> f64 {
    let scale = 10f64.powi(decimals as i32);
    if (x * scale).round() == 0.0 {
        0.0
    } else {
        x
    }
}

/// Calendar and value checks shared by [`DailyTable::new`] and the CSV reader.
fn check_rows(path: &Path, rows: &[DailyRecord], locations: &[String]) -> Result<()> {
    let Some(first) = rows.first() else {
        return Err(Error::input(
            path,
            "",
            "the table has no rows (expected whole years of days)",
        ));
    };
    if (first.month, first.day) != (1, 1) {
        return Err(Error::input(
            path,
            locations[0].as_str(),
            format!(
                "the table starts on {}; expected 1 January (one episode per calendar year)",
                date(first.year, first.month, first.day)
            ),
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        let loc = |col: &str| format!("{}, column '{col}'", locations[i]);
        if r.month == 0 || r.month > 12 || r.day == 0 || r.day > days_in_month(r.year, r.month) {
            return Err(Error::input(
                path,
                loc("day"),
                format!("{} is not a calendar day", date(r.year, r.month, r.day)),
            ));
        }
        if i > 0 {
            let p = rows[i - 1];
            let expected = next_day(p.year, p.month, p.day);
            // A 365-day table (29 February merged away) goes from 28 February to 1 March.
            let skips_leap_day =
                expected == (p.year, 2, 29) && (r.year, r.month, r.day) == (p.year, 3, 1);
            if (r.year, r.month, r.day) != expected && !skips_leap_day {
                let got = (r.year, r.month, r.day);
                let why = if got <= (p.year, p.month, p.day) {
                    "dates out of order or repeated"
                } else {
                    "days are missing"
                };
                return Err(Error::input(
                    path,
                    locations[i].as_str(),
                    format!(
                        "{} follows {}; expected {} ({why})",
                        date(r.year, r.month, r.day),
                        date(p.year, p.month, p.day),
                        date(expected.0, expected.1, expected.2)
                    ),
                ));
            }
        }
        for (col, v) in [
            ("level", r.level),
            ("release", r.release),
            ("inflow", r.inflow),
            ("demand", r.demand),
        ] {
            if !v.is_finite() {
                return Err(Error::input(
                    path,
                    loc(col),
                    format!("value {v} is not finite"),
                ));
            }
        }
        if r.release < 0.0 {
            return Err(Error::input(
                path,
                loc("release"),
                format!("release {} m³/s is negative (expected ≥ 0)", r.release),
            ));
        }
        if r.demand < 0.0 {
            return Err(Error::input(
                path,
                loc("demand"),
                format!("demand {} m³/s is negative (expected ≥ 0)", r.demand),
            ));
        }
    }
    let last = rows[rows.len() - 1];
    if (last.month, last.day) != (12, 31) {
        return Err(Error::input(
            path,
            locations[rows.len() - 1].as_str(),
            format!(
                "the table ends on {}; expected 31 December (one episode per calendar year)",
                date(last.year, last.month, last.day)
            ),
        ));
    }
    Ok(())
}

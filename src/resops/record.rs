//! Reading a ResOpsUS daily file into a [`DailySeries`]: one slot per calendar day from the first to
//! the last date, `None` where the file has `NA` (or no row).
//!
//! Columns are found by header name (case-insensitive; other columns are ignored):
//! `date` (YYYY-MM-DD), `storage` (MCM), `inflow` (m³/s), `outflow` or `release` (m³/s), and
//! optionally `elevation` or `level` (m) and `evaporation` (m³/s, ResOpsUS's unit for it).
//! Rules:
//!
//! - `NA` or an empty field is a missing value; anything else must be a finite number, or the
//!   file is refused with an error naming the line (the header is line 1) and the column;
//! - a date that is not a calendar day, or that comes before the previous row's date, is an
//!   error;
//! - a repeated date keeps the first row and drops the repeat, with a warning naming both lines
//!   (and whether their values differ);
//! - dates absent between two rows are missing days, with a warning naming them.

use std::path::Path;

use super::{Warning, WarningKind};
use crate::error::{Error, Result};

/// The series of one ResOpsUS file, one slot per day from `first_day` on.
#[derive(Clone, Debug, PartialEq)]
pub struct DailySeries {
    /// The day number ([`day_number`]) of slot 0.
    pub first_day: i64,
    /// Storage (MCM).
    pub storage: Vec<Option<f64>>,
    /// Inflow (m³/s).
    pub inflow: Vec<Option<f64>>,
    /// Outflow, the release (m³/s).
    pub outflow: Vec<Option<f64>>,
    /// Elevation (m), when the file has the column.
    pub elevation: Option<Vec<Option<f64>>>,
    /// Evaporation (m³/s), when the file has the column.
    pub evaporation: Option<Vec<Option<f64>>>,
    /// Per day: the inflow is not the file's but reconstructed by mass balance
    /// ([`super::reconstruct::inflow`]); all false as read.
    pub inflow_reconstructed: Vec<bool>,
    /// Per day: the release is reconstructed by mass balance ([`super::reconstruct::outflow`]).
    pub outflow_reconstructed: Vec<bool>,
}

impl DailySeries {
    /// Number of days covered.
    pub fn len(&self) -> usize {
        self.storage.len()
    }

    /// Always false: a record has at least one day.
    pub fn is_empty(&self) -> bool {
        self.storage.is_empty()
    }

    /// The day number of the last slot.
    pub fn last_day(&self) -> i64 {
        self.first_day + self.len() as i64 - 1
    }

    /// The value of series `v` on day number `day`, `None` outside the record or where missing.
    pub fn at(&self, v: Variable, day: i64) -> Option<f64> {
        let i = usize::try_from(day - self.first_day).ok()?;
        self.series(v).get(i).copied().flatten()
    }

    /// One of the three series that make an episode.
    pub fn series(&self, v: Variable) -> &[Option<f64>] {
        match v {
            Variable::Storage => &self.storage,
            Variable::Inflow => &self.inflow,
            Variable::Outflow => &self.outflow,
        }
    }
}

/// The three series every kept day needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variable {
    Storage,
    Inflow,
    Outflow,
}

impl Variable {
    /// All three, in order.
    pub const ALL: [Variable; 3] = [Variable::Storage, Variable::Inflow, Variable::Outflow];

    /// The name used in warnings (the ResOpsUS column name).
    pub fn name(self) -> &'static str {
        match self {
            Variable::Storage => "storage",
            Variable::Inflow => "inflow",
            Variable::Outflow => "outflow",
        }
    }
}

/// Days since 1970-01-01 of a Gregorian date (Howard Hinnant's `days_from_civil`).
pub fn day_number(year: i32, month: u32, day: u32) -> i64 {
    let y = i64::from(year) - i64::from(month <= 2);
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The Gregorian date (year, month, day) of a day number.
pub fn civil(days: i64) -> (i32, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    ((yoe + era * 400 + i64::from(m <= 2)) as i32, m, d)
}

/// `YYYY-MM-DD` of a day number.
pub fn date_text(days: i64) -> String {
    let (y, m, d) = civil(days);
    format!("{y:04}-{m:02}-{d:02}")
}

/// The water year of a day: WY y runs from 1 October of y − 1 to 30 September of y.
pub fn water_year(days: i64) -> i32 {
    let (y, m, _) = civil(days);
    if m >= 10 {
        y + 1
    } else {
        y
    }
}

/// Parses `YYYY-MM-DD` (a real calendar day) into a day number.
fn parse_date(text: &str) -> Option<i64> {
    let mut parts = text.split('-');
    let (y, m, d) = (parts.next()?, parts.next()?, parts.next()?);
    if parts.next().is_some() || y.len() != 4 || m.len() != 2 || d.len() != 2 {
        return None;
    }
    let (y, m, d): (i32, u32, u32) = (y.parse().ok()?, m.parse().ok()?, d.parse().ok()?);
    if !(1..=12).contains(&m) || d == 0 {
        return None;
    }
    let n = day_number(y, m, d);
    (civil(n) == (y, m, d)).then_some(n)
}

/// Reads a ResOpsUS file (layout in the module docs); warnings for repeated and absent dates.
pub fn read_record(path: &Path) -> Result<(DailySeries, Vec<Warning>)> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::io(format!("reading the ResOpsUS file {}", path.display()), e))?;
    parse_record(path, &text)
}

/// A trimming CSV reader over `text` (its first row the header) and that header; `path` names
/// the source in errors.
pub(crate) fn csv_reader<'t>(
    path: &Path,
    text: &'t str,
) -> Result<(::csv::Reader<&'t [u8]>, ::csv::StringRecord)> {
    let mut reader = ::csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(::csv::Trim::All)
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| Error::input(path, "line 1", format!("unreadable header: {e}")))?
        .clone();
    Ok((reader, header))
}

/// A row read from the CSV file `path` and its line, or the error naming the line of a
/// malformed row.
pub(crate) fn csv_row(
    path: &Path,
    record: ::csv::Result<::csv::StringRecord>,
) -> Result<(::csv::StringRecord, u64)> {
    let record = record.map_err(|e| {
        let line = e.position().map_or(0, |p| p.line());
        Error::input(path, format!("line {line}"), format!("malformed CSV: {e}"))
    })?;
    let line = record.position().map_or(0, |p| p.line());
    Ok((record, line))
}

/// Parses the text of a ResOpsUS file; `path` names it in errors and warnings.
pub fn parse_record(path: &Path, text: &str) -> Result<(DailySeries, Vec<Warning>)> {
    let file = path.display().to_string();
    let (mut reader, header) = csv_reader(path, text)?;
    let find = |names: &[&str], required: bool| -> Result<Option<usize>> {
        let found: Vec<usize> = header
            .iter()
            .enumerate()
            .filter(|(_, h)| names.iter().any(|n| h.eq_ignore_ascii_case(n)))
            .map(|(i, _)| i)
            .collect();
        match found.as_slice() {
            [] if required => Err(Error::input(
                path,
                "line 1",
                format!(
                    "the header has no column {} (expected date, storage, inflow and outflow; \
                     found: {})",
                    names.join(" or "),
                    header.iter().collect::<Vec<_>>().join(",")
                ),
            )),
            [] => Ok(None),
            [i] => Ok(Some(*i)),
            _ => Err(Error::input(
                path,
                "line 1",
                format!(
                    "the header has {} columns named {} (expected one)",
                    found.len(),
                    names.join(" or ")
                ),
            )),
        }
    };
    let required = |names: &[&str]| find(names, true).map(|c| c.unwrap_or(0));
    let date_col = required(&["date"])?;
    let cols = [
        required(&["storage"])?,
        required(&["inflow"])?,
        required(&["outflow", "release"])?,
    ];
    let elevation_col = find(&["elevation", "level"], false)?;
    let evaporation_col = find(&["evaporation"], false)?;

    let mut warnings = Vec::new();
    let mut first_day: Option<i64> = None;
    let mut series: [Vec<Option<f64>>; 3] = Default::default();
    let mut elevation: Vec<Option<f64>> = Vec::new();
    let mut evaporation: Vec<Option<f64>> = Vec::new();
    // The line each filled slot came from (for the duplicate warnings).
    let mut lines: Vec<u64> = Vec::new();
    for record in reader.records() {
        let (record, line) = csv_row(path, record)?;
        let field = |c: usize| record.get(c).unwrap_or("");
        let raw_date = field(date_col);
        let day = parse_date(raw_date).ok_or_else(|| {
            Error::input(
                path,
                format!("line {line}, column `{}`", &header[date_col]),
                format!("expected a calendar date YYYY-MM-DD, found '{raw_date}'"),
            )
        })?;
        let number = |c: usize| -> Result<Option<f64>> {
            let s = field(c);
            if s.is_empty() || s.eq_ignore_ascii_case("NA") {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(Some(x)),
                _ => Err(Error::input(
                    path,
                    format!("line {line}, column `{}`", &header[c]),
                    format!("expected a finite number or NA, found '{s}'"),
                )),
            }
        };
        let values = [number(cols[0])?, number(cols[1])?, number(cols[2])?];
        let elev = elevation_col.map(number).transpose()?.flatten();
        let evap = evaporation_col.map(number).transpose()?.flatten();
        let start = *first_day.get_or_insert(day);
        let expected = start + lines.len() as i64;
        if day < expected - 1 {
            return Err(Error::input(
                path,
                format!("line {line}, column `{}`", &header[date_col]),
                format!(
                    "{raw_date} comes before the previous row's date {} (expected increasing \
                     dates)",
                    date_text(expected - 1)
                ),
            ));
        }
        if day == expected - 1 {
            let i = lines.len() - 1;
            let same = (0..3).all(|k| series[k][i] == values[k]);
            warnings.push(Warning::new(
                &file,
                WarningKind::DuplicateDate,
                Some(water_year(day)),
                (day, day),
                format!(
                    "{raw_date} appears on lines {} and {line}{}; kept line {}, dropped line \
                     {line}",
                    lines[i],
                    if same {
                        " with the same values"
                    } else {
                        " with different values"
                    },
                    lines[i]
                ),
            ));
            continue;
        }
        if day > expected {
            warnings.push(Warning::new(
                &file,
                WarningKind::AbsentDates,
                Some(water_year(expected)),
                (expected, day - 1),
                format!(
                    "{} dates have no row (before line {line}); treated as missing days",
                    day - expected
                ),
            ));
            for _ in expected..day {
                for s in series.iter_mut() {
                    s.push(None);
                }
                elevation.push(None);
                evaporation.push(None);
                lines.push(0);
            }
        }
        for (s, v) in series.iter_mut().zip(values) {
            s.push(v);
        }
        elevation.push(elev);
        evaporation.push(evap);
        lines.push(line);
    }
    let Some(first_day) = first_day else {
        return Err(Error::input(
            path,
            "",
            "no data rows after the header (expected daily rows)",
        ));
    };
    let [storage, inflow, outflow] = series;
    let days = storage.len();
    Ok((
        DailySeries {
            first_day,
            storage,
            inflow,
            outflow,
            elevation: elevation_col.map(|_| elevation),
            evaporation: evaporation_col.map(|_| evaporation),
            inflow_reconstructed: vec![false; days],
            outflow_reconstructed: vec![false; days],
        },
        warnings,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn day_numbers_round_trip_and_water_years() {
        assert_eq!(day_number(1970, 1, 1), 0);
        for d in [-800_000, -1, 0, 59, 365, 11_016, 20_000] {
            let (y, m, dd) = civil(d);
            assert_eq!(day_number(y, m, dd), d);
        }
        assert_eq!(water_year(day_number(1986, 10, 1)), 1987);
        assert_eq!(water_year(day_number(1987, 9, 30)), 1987);
        assert_eq!(parse_date("1987-02-29"), None);
        assert_eq!(parse_date("1988-02-29"), Some(day_number(1988, 2, 29)));
        assert_eq!(parse_date("1988-2-29"), None);
    }
}

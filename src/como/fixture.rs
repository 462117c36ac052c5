//! The shipped 1946–2010 Lake Como history (a calibrated simulation standing in for the
//! proprietary records; `fixtures/como/daily.csv`, about 1 MB), embedded with `include_str!` so
//! that `regimewatch replay` and the examples work from any directory. Feature `como`.

use crate::como::DailyTable;
use crate::error::Result;

/// The shipped 1946–2010 history (simulated; `fixtures/como/daily.csv`), embedded in the binary so
/// that `regimewatch replay` works from any directory.
pub const FIXTURE_DAILY_CSV: &str = include_str!("../../fixtures/como/daily.csv");

/// The name the embedded fixture goes by in reports and errors.
pub const FIXTURE_NAME: &str = "embedded fixture fixtures/como/daily.csv";

/// The embedded fixture as a daily table.
pub fn fixture_table() -> Result<DailyTable> {
    DailyTable::parse_csv(std::path::Path::new(FIXTURE_NAME), FIXTURE_DAILY_CSV)
}

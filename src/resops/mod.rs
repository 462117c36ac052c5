//! ResOpsUS reservoirs (Steyaert et al. 2022, *Scientific Data* 9:34): a daily file of one
//! reservoir → a [`Dataset`] of one episode per water year, with every repair and every
//! data-quality finding reported as a [`Warning`]. docs/reservoirs.md describes the format, the
//! rules, the features and the measured results.
//!
//! | step | module |
//! |---|---|
//! | the file: columns by name, `NA`, dates, repeated and absent dates | [`record`] |
//! | missing inflow reconstructed by mass balance (storage change + release + evaporation) | [`reconstruct`] |
//! | water years (1 Oct – 30 Sep, labelled by the year they end), left out or gaps filled | [`years`] |
//! | quality checks: capacity, mass balance, scale changes, flat sensors, negative flows | [`quality`] |
//! | state, action, reward features → [`Dataset`] | [`pipeline`] |
//! | a folder of reservoirs: segmented, clustered by intention, compared with GRanD main use | [`crate::studies::fleet`] |
//! | a change-free history: the dam's own inflows under one fitted policy (the real-hydrology null) | [`simulate`] |
//!
//! [`load`] runs them all and fits the linear-Gaussian BC once to report its R².

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::policy::{BcReport, GaussianBcOptions, LinearGaussian};

pub mod pipeline;
pub mod quality;
pub mod reconstruct;
pub mod record;
pub mod simulate;
pub mod years;

pub use pipeline::{Scales, FEATURE_NAMES, STATE_NAMES};
pub use record::{parse_record, read_record, DailySeries};
pub use years::WaterYear;

/// The discount of a daily episode (as for Lake Como's daily years).
pub const DEFAULT_GAMMA: f64 = 0.9999;

/// What a warning is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningKind {
    /// A date repeated; the first row kept.
    DuplicateDate,
    /// Dates with no row between two rows; treated as missing days.
    AbsentDates,
    /// A water year left out (too many missing days, or a gap too long to fill).
    YearLeftOut,
    /// Short gaps filled by linear interpolation.
    GapFilled,
    /// Storage above the GRanD capacity.
    AboveCapacity,
    /// The water balance does not close.
    MassBalance,
    /// An abrupt change of scale (units).
    ScaleChange,
    /// A long run of identical values.
    FlatSensor,
    /// Negative inflow or outflow.
    NegativeFlow,
    /// Missing inflow reconstructed by mass balance (one warning per water year, with its count).
    InflowReconstructed,
    /// Missing release reconstructed by mass balance (one warning per water year).
    OutflowReconstructed,
}

impl WarningKind {
    /// The serde name (snake case).
    pub fn name(self) -> &'static str {
        match self {
            WarningKind::DuplicateDate => "duplicate_date",
            WarningKind::AbsentDates => "absent_dates",
            WarningKind::YearLeftOut => "year_left_out",
            WarningKind::GapFilled => "gap_filled",
            WarningKind::AboveCapacity => "above_capacity",
            WarningKind::MassBalance => "mass_balance",
            WarningKind::ScaleChange => "scale_change",
            WarningKind::FlatSensor => "flat_sensor",
            WarningKind::NegativeFlow => "negative_flow",
            WarningKind::InflowReconstructed => "inflow_reconstructed",
            WarningKind::OutflowReconstructed => "outflow_reconstructed",
        }
    }
}

/// One repair or data-quality finding: which file, which water year and dates, what was found
/// and what was done.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// The file.
    pub file: String,
    /// What it is about.
    pub kind: WarningKind,
    /// The water year (`None` for findings about the whole record).
    pub water_year: Option<i32>,
    /// First and last date concerned (YYYY-MM-DD).
    pub dates: [String; 2],
    /// What was found and what was done.
    pub detail: String,
}

impl Warning {
    /// A warning over the day numbers `(from, to)`.
    pub fn new(
        file: &str,
        kind: WarningKind,
        water_year: Option<i32>,
        (from, to): (i64, i64),
        detail: String,
    ) -> Self {
        Warning {
            file: file.to_string(),
            kind,
            water_year,
            dates: [record::date_text(from), record::date_text(to)],
            detail,
        }
    }

    /// Where it is, as an error location: `WY 1987 (1986-10-01..1987-09-30)`.
    pub fn location(&self) -> String {
        let span = if self.dates[0] == self.dates[1] {
            self.dates[0].clone()
        } else {
            format!("{}..{}", self.dates[0], self.dates[1])
        };
        match self.water_year {
            Some(y) => format!("WY {y} ({span})"),
            None => span,
        }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}, {}: {}: {}",
            self.file,
            self.location(),
            self.kind.name(),
            self.detail
        )
    }
}

/// How a ResOpsUS file becomes episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResopsSettings {
    /// A water year with more than this share of missing days is left out (default 0.10).
    pub max_missing_share: f64,
    /// Runs of missing values up to this many days are filled by linear interpolation; longer
    /// runs leave their water year out (default 7).
    pub max_gap_days: usize,
    /// Runs of this many identical values are a flat sensor (default 30).
    pub flat_days: usize,
    /// A mass-balance residual above this share of the year's gross flow volume is reported
    /// (default 0.25).
    pub mass_balance_share: f64,
    /// The whole record's largest storage below this share of the GRanD capacity is a scale
    /// problem (default 0.05).
    pub scale_share: f64,
    /// The GRanD table (`reservoirs.csv`: columns `id` and `cap_mcm`), which must hold the
    /// reservoir (an error otherwise); `None`: the file `reservoirs.csv` beside the data file,
    /// if there is one and it has the reservoir (no capacity checks otherwise).
    pub grand: Option<PathBuf>,
    /// Every warning becomes an error.
    pub strict: bool,
    /// Discount γ (default [`DEFAULT_GAMMA`]).
    pub gamma: f64,
    /// Missing inflow is reconstructed by mass balance where storage and release are known
    /// ([`reconstruct`]; default true). Off: a day without the file's inflow is missing.
    pub reconstruct_inflow: bool,
    /// Missing release is reconstructed by mass balance where storage and the file's inflow are
    /// known ([`reconstruct::outflow`]; default true).
    pub reconstruct_outflow: bool,
}

impl Default for ResopsSettings {
    fn default() -> Self {
        ResopsSettings {
            max_missing_share: 0.10,
            max_gap_days: 7,
            flat_days: 30,
            mass_balance_share: 0.25,
            scale_share: 0.05,
            grand: None,
            strict: false,
            gamma: DEFAULT_GAMMA,
            reconstruct_inflow: true,
            reconstruct_outflow: true,
        }
    }
}

impl ResopsSettings {
    /// Checks every setting is in range: [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if !(0.0..1.0).contains(&self.max_missing_share) {
            return Err(Error::setting(
                "max_missing_share",
                self.max_missing_share,
                "0 ≤ share < 1",
            ));
        }
        if self.flat_days < 2 {
            return Err(Error::setting("flat_days", self.flat_days, "at least 2"));
        }
        if !(self.mass_balance_share > 0.0 && self.mass_balance_share.is_finite()) {
            return Err(Error::setting(
                "mass_balance_share",
                self.mass_balance_share,
                "a finite share > 0",
            ));
        }
        if !(0.0..=1.0).contains(&self.scale_share) {
            return Err(Error::setting(
                "scale_share",
                self.scale_share,
                "0 ≤ share ≤ 1",
            ));
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(Error::setting("gamma", self.gamma, "0 < gamma ≤ 1"));
        }
        Ok(())
    }
}

/// The GRanD capacity of a reservoir, and where it came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Capacity {
    /// GRanD `cap_mcm` (MCM).
    pub mcm: f64,
    /// The table it was read from.
    pub source: String,
}

/// What the loader kept and found, per reservoir.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Summary {
    /// The file.
    pub file: String,
    /// The GRanD id from the file name `ResOpsUS_<id>.csv`.
    pub id: Option<u32>,
    /// Water years spanned by the record (first, last).
    pub span: [i32; 2],
    /// Kept water years (the episodes), in order.
    pub kept: Vec<i32>,
    /// Water years left out.
    pub left_out: Vec<i32>,
    /// The GRanD capacity, when found.
    pub capacity: Option<Capacity>,
    /// The record-wide scales and thresholds of the features.
    pub scales: Scales,
    /// Mass-balance residual ε_y of each kept year as a share of its gross flow volume.
    pub mass_balance: Vec<f64>,
    /// Days of each kept year whose inflow was reconstructed by mass balance (in `kept`'s order).
    pub reconstructed_inflow_days: Vec<usize>,
    /// Days of each kept year whose release was reconstructed by mass balance.
    pub reconstructed_outflow_days: Vec<usize>,
    /// Warnings by kind.
    pub warning_counts: Vec<(WarningKind, usize)>,
    /// The linear-Gaussian BC fitted on every kept year (σ = 1, no ridge): its R² says how much
    /// of the release the state explains.
    pub bc: BcReport,
}

/// A loaded reservoir: the dataset, every warning, and the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Reservoir {
    pub dataset: Dataset,
    pub warnings: Vec<Warning>,
    pub summary: Summary,
}

/// True when `path` is a file whose first line names the columns `date`, `storage`, `inflow`
/// and `outflow` (in any order, any case): a ResOpsUS daily file, as `cluster --expert`
/// recognises one.
pub fn is_resops_file(path: &Path) -> bool {
    use std::io::BufRead as _;
    let Ok(file) = std::fs::File::open(path) else {
        return false;
    };
    let mut first = String::new();
    if std::io::BufReader::new(file).read_line(&mut first).is_err() {
        return false;
    }
    let names: Vec<String> = first
        .trim()
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_ascii_lowercase())
        .collect();
    ["date", "storage", "inflow", "outflow"]
        .iter()
        .all(|c| names.iter().any(|n| n == c))
}

/// The GRanD id in a file name `ResOpsUS_<id>.csv`.
pub fn id_from_file_name(path: &Path) -> Option<u32> {
    path.file_stem()?
        .to_str()?
        .strip_prefix("ResOpsUS_")?
        .parse()
        .ok()
}

/// The text of the GRanD table `path`.
pub(crate) fn read_grand_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path)
        .map_err(|e| Error::io(format!("reading the GRanD table {}", path.display()), e))
}

/// The `cap_mcm` of dam `id` in a GRanD table (a CSV with columns `id` and `cap_mcm`, found by
/// name); `Ok(None)` when the table has no row for `id` or its capacity is `NA`.
pub fn grand_capacity(path: &Path, id: u32) -> Result<Option<f64>> {
    let text = read_grand_text(path)?;
    let (mut reader, header) = record::csv_reader(path, &text)?;
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h.eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                Error::input(
                    path,
                    "line 1",
                    format!("the GRanD table has no column `{name}` (expected id and cap_mcm)"),
                )
            })
    };
    let (id_col, cap_col) = (col("id")?, col("cap_mcm")?);
    for record in reader.records() {
        let (record, line) = record::csv_row(path, record)?;
        if record.get(id_col).and_then(|s| s.parse::<u32>().ok()) != Some(id) {
            continue;
        }
        let text = record.get(cap_col).unwrap_or("");
        if text.eq_ignore_ascii_case("NA") || text.is_empty() {
            return Ok(None);
        }
        return match text.parse::<f64>() {
            Ok(c) if c.is_finite() && c > 0.0 => Ok(Some(c)),
            _ => Err(Error::input(
                path,
                format!("line {line}, column `cap_mcm`"),
                format!("expected a capacity > 0 in MCM, found '{text}'"),
            )),
        };
    }
    Ok(None)
}

/// Loads a ResOpsUS file: record → water years → quality checks → dataset, and the BC report.
/// With `strict`, the first warning is an [`Error::Input`] (the count of the others in its text).
pub fn load(path: &Path, settings: &ResopsSettings) -> Result<Reservoir> {
    settings.validate()?;
    let (mut record, warnings) = read_record(path)?;
    if settings.reconstruct_inflow {
        reconstruct::inflow(&mut record);
    }
    if settings.reconstruct_outflow {
        reconstruct::outflow(&mut record);
    }
    finish(path, &record, settings, warnings)
}

/// [`load`] of a file's text already in memory (e.g. a fixture embedded in a binary); `path`
/// names it in errors and warnings (and its file name gives the GRanD id).
pub fn load_text(path: &Path, text: &str, settings: &ResopsSettings) -> Result<Reservoir> {
    settings.validate()?;
    let (mut record, warnings) = parse_record(path, text)?;
    if settings.reconstruct_inflow {
        reconstruct::inflow(&mut record);
    }
    if settings.reconstruct_outflow {
        reconstruct::outflow(&mut record);
    }
    finish(path, &record, settings, warnings)
}

fn finish(
    path: &Path,
    record: &DailySeries,
    settings: &ResopsSettings,
    mut warnings: Vec<Warning>,
) -> Result<Reservoir> {
    from_record(path, record, settings, &mut warnings)
        .map(|(dataset, summary)| Reservoir {
            dataset,
            warnings,
            summary,
        })
        .and_then(|r| {
            if settings.strict && !r.warnings.is_empty() {
                let w = &r.warnings[0];
                return Err(Error::input(
                    path,
                    w.location(),
                    format!(
                        "{}: {} (strict: {} warnings in all turned into an error)",
                        w.kind.name(),
                        w.detail,
                        r.warnings.len()
                    ),
                ));
            }
            Ok(r)
        })
}

/// The dataset and summary of a parsed record (the warnings of every step appended).
pub fn from_record(
    path: &Path,
    record: &DailySeries,
    settings: &ResopsSettings,
    warnings: &mut Vec<Warning>,
) -> Result<(Dataset, Summary)> {
    let file = path.display().to_string();
    let (kept, left_out) = years::water_years(&file, record, settings, warnings);
    if kept.is_empty() {
        return Err(Error::input(
            path,
            "",
            format!(
                "no water year is usable: all {} are left out (see the warnings: {})",
                left_out.len(),
                warnings
                    .iter()
                    .take(3)
                    .map(|w| w.to_string())
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        ));
    }
    let id = id_from_file_name(path);
    // An explicit GRanD table must give this reservoir's capacity; the table found beside the
    // file is used when it does.
    let capacity = match (&settings.grand, id) {
        (Some(table), Some(id)) => Some(grand_capacity(table, id)?.ok_or_else(|| {
            Error::input(
                table,
                "column `id`",
                format!(
                    "no row with id {id} and a capacity (expected the GRanD row of {})",
                    path.display()
                ),
            )
        })?),
        (Some(table), None) => {
            return Err(Error::input(
                path,
                "",
                format!(
                    "the file name has no GRanD id to look up in {} (expected \
                     ResOpsUS_<id>.csv)",
                    table.display()
                ),
            ))
        }
        (None, Some(id)) => match path.parent().map(|p| p.join("reservoirs.csv")) {
            Some(beside) if beside.is_file() => grand_capacity(&beside, id)?,
            _ => None,
        },
        (None, None) => None,
    };
    let grand = settings.grand.clone().or_else(|| {
        let beside = path.parent()?.join("reservoirs.csv");
        beside.is_file().then_some(beside)
    });
    let capacity = capacity.map(|mcm| Capacity {
        mcm,
        source: grand.map_or_else(String::new, |t| t.display().to_string()),
    });
    quality::check(
        &file,
        &kept,
        capacity.as_ref().map(|c| c.mcm),
        settings,
        warnings,
    );
    let sc = pipeline::scales(&file, &kept)?;
    let dataset = pipeline::dataset(&file, &kept, &sc, settings.gamma)?;
    let (_, bc) = LinearGaussian::fit(&dataset.episodes, &GaussianBcOptions::default())?;
    let mut counts: Vec<(WarningKind, usize)> = Vec::new();
    for w in warnings.iter() {
        match counts.iter_mut().find(|(k, _)| *k == w.kind) {
            Some((_, n)) => *n += 1,
            None => counts.push((w.kind, 1)),
        }
    }
    counts.sort();
    let span = [
        record::water_year(record.first_day),
        record::water_year(record.last_day()),
    ];
    let mass_balance = kept
        .iter()
        .map(|y| {
            let (eps, gross) = quality::mass_balance(y);
            if gross > 0.0 {
                eps / gross
            } else {
                0.0
            }
        })
        .collect();
    Ok((
        dataset,
        Summary {
            file,
            id,
            span,
            kept: kept.iter().map(|y| y.year).collect(),
            left_out,
            capacity,
            scales: sc,
            mass_balance,
            reconstructed_inflow_days: kept.iter().map(|y| y.reconstructed_inflow_days).collect(),
            reconstructed_outflow_days: kept.iter().map(|y| y.reconstructed_outflow_days).collect(),
            warning_counts: counts,
            bc,
        },
    ))
}

//! The fleet report: every reservoir of a folder segmented, then MI-Σ-GIRL across reservoirs
//! (which dams share intentions), compared with their GRanD main use. docs/reservoirs.md,
//! "Fleet report", gives the command and the results on the 24 reference reservoirs.
//!
//! 1. Every `*.csv` file of the folder except the GRanD table is a reservoir, loaded by
//!    [`crate::resops::load`] with its warnings; a file that fails to load or to segment is reported
//!    with its error and the others go on (files that are not `.csv` are listed as ignored).
//! 2. Each reservoir is segmented by [`crate::studies::segment::segment_data`] (the behaviour cost) — the code path of
//!    `segment --resops`, with the same settings, so its numbers are `segment`'s — and becomes
//!    one MI-Σ-GIRL expert from its whole record ([`Expert::from_demonstrations`]), whose own
//!    Σ-GIRL weights get episode-bootstrap intervals. The reservoirs run in parallel
//!    ([`crate::base::parallel::map`], one worker per core, each reservoir's own loops on one thread:
//!    no value depends on the thread count).
//! 3. The experts are clustered into k intentions ([`crate::cluster::cluster`]; k defaults to
//!    the number of distinct GRanD main uses among the reservoirs that ran) and the partition is
//!    compared with the main uses: the contingency table clusters × main use, the adjusted Rand
//!    index (Hubert & Arabie 1985) and its permutation p-value (main uses shuffled among the
//!    reservoirs, seeded).
//!
//! Why one expert per reservoir and not per regime: GRanD gives one main use per dam, so the
//! comparison is per dam; the regimes of each dam are in its segmentation and the timeline.
//!
//! The features are comparable across reservoirs: every dataset has the same three features,
//! by the same names and in the same order ([`crate::resops::FEATURE_NAMES`], checked here), each
//! dimensionless and scaled by the reservoir's own record (its mean release, its storage
//! percentiles), so a weight says how much a dam cares about its *own* shortfall, flood and
//! drought thresholds.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::cluster::{self, ClusterSettings, Clustering, Expert, ExpertSummary};
use crate::error::{Error, Result};
use crate::fit::uncertainty::{bootstrap_regimes, WeightIntervals};
use crate::resops::{ResopsSettings, Summary, Warning, FEATURE_NAMES};
use crate::studies::segment::{segment_data, DataSegment, SegmentDataSettings};

/// A reservoir's row of the GRanD table (`reservoirs.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GrandInfo {
    /// GRanD id (column `id`).
    pub id: u32,
    /// Column `dam_name` (empty when the table has none).
    pub dam_name: String,
    /// Column `main_use`; `None` when empty or `NA`.
    pub main_use: Option<String>,
}

/// The rows of a GRanD table: columns `id` (required), `dam_name` and `main_use` (by name; a
/// table without `main_use` is an error, since the fleet report compares with it).
pub fn read_grand(path: &Path) -> Result<Vec<GrandInfo>> {
    let text = crate::resops::read_grand_text(path)?;
    let (mut reader, header) = crate::resops::record::csv_reader(path, &text)?;
    let col = |name: &str| header.iter().position(|h| h.eq_ignore_ascii_case(name));
    let missing = |name: &str| {
        Error::input(
            path,
            "line 1",
            format!("the GRanD table has no column `{name}` (expected id and main_use)"),
        )
    };
    let id_col = col("id").ok_or_else(|| missing("id"))?;
    let use_col = col("main_use").ok_or_else(|| missing("main_use"))?;
    let name_col = col("dam_name");
    let mut rows = Vec::new();
    for record in reader.records() {
        let (record, line) = crate::resops::record::csv_row(path, record)?;
        let text = record.get(id_col).unwrap_or("");
        let id = text.parse::<u32>().map_err(|_| {
            Error::input(
                path,
                format!("line {line}, column `id`"),
                format!("expected a GRanD id (a whole number), found '{text}'"),
            )
        })?;
        let main_use = record
            .get(use_col)
            .filter(|s| !s.is_empty() && !s.eq_ignore_ascii_case("NA"))
            .map(str::to_string);
        let dam_name = name_col
            .and_then(|c| record.get(c))
            .unwrap_or("")
            .to_string();
        rows.push(GrandInfo {
            id,
            dam_name,
            main_use,
        });
    }
    Ok(rows)
}

/// How the fleet is run.
#[derive(Clone, Debug, PartialEq)]
pub struct FleetSettings {
    /// The loader (its `grand`: the GRanD table every reservoir must be in; `None`: the
    /// folder's `reservoirs.csv` when there is one).
    pub resops: ResopsSettings,
    /// Each reservoir's segmentation (its bootstrap also gives the whole-record intervals).
    pub segment: SegmentDataSettings,
    /// The number of intentions k (`None`: the number of distinct main uses among the
    /// reservoirs that ran, at least 1 and at most their number).
    pub clusters: Option<usize>,
    /// The clustering.
    pub cluster: ClusterSettings,
    /// Permutations of the main uses for the p-value of the adjusted Rand index.
    pub agreement_permutations: usize,
    /// Seed of those permutations.
    pub agreement_seed: u64,
    /// Workers over reservoirs (0 = all cores).
    pub threads: usize,
}

/// One reservoir that ran.
#[derive(Clone, Debug)]
pub struct ReservoirRun {
    /// What the loader kept and found.
    pub summary: Summary,
    /// One label per episode (the water year).
    pub labels: Vec<String>,
    /// The segmentation and what each regime balances (as `segment --resops`).
    pub segment: DataSegment,
    /// The change points confirmed by the calibrated test (p ≤ α): the change points of the
    /// penalized segmentation when the calibration reports a change, else none (episodes).
    pub confirmed: Vec<usize>,
    /// Σ-GIRL on the whole record (`fit`'s pipeline: the same as its intervals).
    pub whole_weights: Vec<f64>,
    /// Their episode-bootstrap intervals (`None`: bootstrap off, or it failed: `whole_note`).
    pub whole_intervals: Option<WeightIntervals>,
    /// Why there are no whole-record intervals, when there are none.
    pub whole_note: Option<String>,
    /// Why the whole record does not identify ω (empty: identified), from the `fit` pipeline
    /// on every kept year ([`crate::girl::identify`]); the weights are then no finding.
    pub whole_not_identified: Vec<String>,
    /// The expert's summary (episodes, parameters, loss).
    pub expert: ExpertSummary,
    /// Wall time (s) of the segmentation, and of the whole-record expert and intervals.
    pub segment_seconds: f64,
    pub whole_seconds: f64,
}

/// One file of the folder and what became of it.
#[derive(Clone, Debug)]
pub struct ReservoirReport {
    /// The file's name (in the folder).
    pub name: String,
    /// Its path.
    pub path: PathBuf,
    /// Its GRanD row, when the table has it.
    pub grand: Option<GrandInfo>,
    /// The loader's warnings (empty when it failed).
    pub warnings: Vec<Warning>,
    /// The run, or why there is none (the whole error chain as text).
    pub outcome: std::result::Result<ReservoirRun, String>,
    /// Wall time of this reservoir (s).
    pub seconds: f64,
}

impl ReservoirReport {
    /// The main use, or `"unknown"`.
    pub fn main_use(&self) -> &str {
        self.grand
            .as_ref()
            .and_then(|g| g.main_use.as_deref())
            .unwrap_or("unknown")
    }
}

/// Clusters against main uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// The main uses, in the table's column order (sorted).
    pub uses: Vec<String>,
    /// `counts[j][u]`: reservoirs of cluster j with main use `uses[u]` (reservoirs with a known
    /// main use only).
    pub counts: Vec<Vec<usize>>,
    /// Reservoirs compared (those with a known main use).
    pub n: usize,
    /// Reservoirs left out of the comparison for want of a main use.
    pub unknown_use: Vec<String>,
    /// Adjusted Rand index of clusters vs main uses: 1 identical partitions, ≈ 0 chance.
    pub adjusted_rand_index: f64,
    /// P(ARI ≥ observed) when the main uses are shuffled among the reservoirs: (1 + #{ARI_b ≥
    /// ARI})/(1 + B).
    pub p_value: f64,
    /// B.
    pub permutations: usize,
    /// Seed of the shuffles.
    pub seed: u64,
    /// p > 0.05: the agreement is what chance gives.
    pub at_chance: bool,
}

/// The fleet report.
#[derive(Debug)]
pub struct Fleet {
    /// The folder.
    pub dir: PathBuf,
    /// The GRanD table used, if any.
    pub grand: Option<PathBuf>,
    /// One entry per reservoir file, in file-name order.
    pub reservoirs: Vec<ReservoirReport>,
    /// Files of the folder that are neither a `.csv` reservoir file nor the GRanD table.
    pub ignored: Vec<String>,
    /// The clustering of the reservoirs that ran (`None` when none ran).
    pub clustering: Option<Clustering>,
    /// Whether k was given or taken from the number of main uses.
    pub k_rule: String,
    /// Clusters vs main uses (`None` without main uses).
    pub agreement: Option<Agreement>,
    /// Why there is no agreement, when there is none.
    pub agreement_note: Option<String>,
    /// The covariance estimate of every Σ-GIRL fit.
    pub covariance: crate::girl::CovarianceKind,
    /// The settings of each reservoir's segmentation and weight intervals.
    pub segment: SegmentDataSettings,
    /// Worker threads over reservoirs.
    pub threads: usize,
    /// Wall time of the whole report (s), and of the clustering.
    pub seconds: f64,
    pub cluster_seconds: f64,
}

impl Fleet {
    /// The cluster of reservoir `i` (by position in [`Fleet::reservoirs`]), if it ran.
    pub fn cluster_of(&self, i: usize) -> Option<usize> {
        let c = self.clustering.as_ref()?;
        let name = &self.reservoirs.get(i)?.name;
        c.names.iter().position(|n| n == name).map(|p| c.labels[p])
    }
}

/// The reservoir files of `dir` (sorted), and the other files (ignored), leaving out the
/// GRanD table `grand`.
fn reservoir_files(dir: &Path, grand: Option<&Path>) -> Result<(Vec<PathBuf>, Vec<String>)> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| Error::io(format!("reading the folder {}", dir.display()), e))?;
    let mut files = Vec::new();
    let mut ignored = Vec::new();
    for entry in entries {
        let entry =
            entry.map_err(|e| Error::io(format!("reading the folder {}", dir.display()), e))?;
        let path = entry.path();
        if !path.is_file() {
            continue;
        }
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_grand = name.eq_ignore_ascii_case("reservoirs.csv")
            || grand.is_some_and(|g| same_file(g, &path));
        if is_grand {
            continue;
        }
        if path
            .extension()
            .is_some_and(|x| x.eq_ignore_ascii_case("csv"))
        {
            files.push(path);
        } else {
            ignored.push(name);
        }
    }
    files.sort();
    ignored.sort();
    Ok((files, ignored))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Loads, segments and fits one reservoir: its warnings, and the run (with its expert) or the
/// error.
fn run_one(
    path: &Path,
    settings: &FleetSettings,
    segment: &SegmentDataSettings,
) -> (
    Vec<Warning>,
    std::result::Result<(ReservoirRun, Expert), String>,
) {
    let r = match crate::resops::load(path, &settings.resops) {
        Ok(r) => r,
        Err(e) => return (Vec::new(), Err(e.to_string())),
    };
    let warnings = r.warnings.clone();
    let run = || -> Result<(ReservoirRun, Expert)> {
        let data = &r.dataset;
        if data.feature_names != FEATURE_NAMES {
            return Err(Error::Invalid(format!(
                "features {:?}, expected {:?} (every reservoir needs the same features)",
                data.feature_names, FEATURE_NAMES
            )));
        }
        let t = Instant::now();
        let seg = segment_data(data, segment)?;
        let segment_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let confirmed = match (&seg.calibration, seg.result.selected()) {
            (Some(c), Some(s)) if c.change_detected => s.change_points.clone(),
            _ => Vec::new(),
        };
        let mut irl = segment.irl.clone();
        irl.girl.simplex = settings.cluster.simplex.clone();
        let name = file_name(path);
        let expert = Expert::from_demonstrations(&name, data, &irl)?;
        let n = data.episodes.len();
        // The whole record through `fit`'s pipeline, as its bootstrap intervals below are: its
        // weights (silent features set aside) and whether the data identify them.
        let whole = crate::fit::fit_episodes(
            &data.episodes,
            data.gamma,
            &data.state_names,
            data.feature_names.clone(),
            &irl,
        )?;
        let whole_not_identified = whole.solution.diagnostics.not_identified.clone();
        let (whole_intervals, whole_note) = match &segment.bootstrap {
            None => (None, Some("bootstrap turned off".to_string())),
            Some(b) => {
                match bootstrap_regimes(&data.episodes, data.gamma, &[(0, n - 1)], &irl, b) {
                    Ok(mut v) => (v.pop(), None),
                    Err(e) => (None, Some(e.to_string())),
                }
            }
        };
        Ok((
            ReservoirRun {
                summary: r.summary.clone(),
                labels: data.labels.clone(),
                segment: seg,
                confirmed,
                whole_weights: whole.solution.weights,
                whole_intervals,
                whole_note,
                whole_not_identified,
                expert: (&expert).into(),
                segment_seconds,
                whole_seconds: t.elapsed().as_secs_f64(),
            },
            expert,
        ))
    };
    (warnings, run().map_err(|e| e.to_string()))
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into(),
    )
}

/// Runs the fleet report on the reservoir files of `dir`. `progress` is called with each
/// file's name and the number of files when the file is done (from the worker threads). Errors only for what stops the whole
/// report (an unreadable folder or GRanD table, settings out of range); a reservoir's failure
/// is in its [`ReservoirReport::outcome`].
pub fn run(
    dir: &Path,
    settings: &FleetSettings,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Fleet> {
    let started = Instant::now();
    settings.resops.validate()?;
    settings.segment.validate()?;
    settings.cluster.validate()?;
    let grand = settings.resops.grand.clone().or_else(|| {
        let beside = dir.join("reservoirs.csv");
        beside.is_file().then_some(beside)
    });
    let table = grand.as_deref().map(read_grand).transpose()?;
    let (files, ignored) = reservoir_files(dir, grand.as_deref())?;
    if files.is_empty() {
        return Err(Error::input(
            dir,
            "",
            "no reservoir file (*.csv other than reservoirs.csv) in the folder",
        ));
    }
    let threads = crate::base::parallel::resolve_threads(settings.threads).min(files.len());
    let segment = settings.segment.clone().with_threads(1);
    let runs = crate::base::parallel::map(files.len(), threads, |i| {
        let t = Instant::now();
        let out = run_one(&files[i], settings, &segment);
        progress(&file_name(&files[i]), files.len());
        (out, t.elapsed().as_secs_f64())
    });
    let mut reservoirs = Vec::with_capacity(files.len());
    let mut experts = Vec::new();
    for (path, ((warnings, outcome), seconds)) in files.iter().zip(runs) {
        let id = crate::resops::id_from_file_name(path);
        let grand = table
            .as_ref()
            .and_then(|t| t.iter().find(|g| Some(g.id) == id).cloned());
        let outcome = outcome.map(|(run, expert)| {
            experts.push(expert);
            run
        });
        reservoirs.push(ReservoirReport {
            name: file_name(path),
            path: path.clone(),
            grand,
            warnings,
            outcome,
            seconds,
        });
    }
    let ran: Vec<&ReservoirReport> = reservoirs.iter().filter(|r| r.outcome.is_ok()).collect();
    let uses: BTreeSet<&str> = ran
        .iter()
        .filter_map(|r| r.grand.as_ref()?.main_use.as_deref())
        .collect();
    let m = experts.len();
    let (k, k_rule) = match settings.clusters {
        Some(k) => (k, format!("k = {k}, as given")),
        None => {
            let k = uses.len().clamp(1, m.max(1));
            (
                k,
                format!(
                    "k = {k}: the number of distinct GRanD main uses among the {m} reservoirs \
                     that ran"
                ),
            )
        }
    };
    let t = Instant::now();
    let clustering = if m == 0 {
        None
    } else {
        Some(cluster::cluster(&experts, k.min(m), &settings.cluster)?)
    };
    let cluster_seconds = t.elapsed().as_secs_f64();
    let (agreement, agreement_note) = match (&clustering, uses.is_empty()) {
        (None, _) => (None, Some("no reservoir ran".to_string())),
        (Some(_), true) => (
            None,
            Some(match &grand {
                None => "no GRanD table (pass --grand reservoirs.csv)".to_string(),
                Some(g) => format!("no reservoir that ran has a main use in {}", g.display()),
            }),
        ),
        (Some(c), false) => {
            let mut names = Vec::new();
            let mut clusters = Vec::new();
            let mut use_of = Vec::new();
            let mut unknown = Vec::new();
            for r in &ran {
                let Some(p) = c.names.iter().position(|n| *n == r.name) else {
                    continue;
                };
                match r.grand.as_ref().and_then(|g| g.main_use.as_deref()) {
                    Some(u) => {
                        names.push(r.name.clone());
                        clusters.push(c.labels[p]);
                        use_of.push(uses.iter().position(|x| *x == u).unwrap_or(0));
                    }
                    None => unknown.push(r.name.clone()),
                }
            }
            let ari = adjusted_rand_index(&clusters, &use_of);
            let b = settings.agreement_permutations;
            let mut rng = crate::base::rng::seeded(settings.agreement_seed);
            let mut shuffled = use_of.clone();
            let mut at_least = 0usize;
            for _ in 0..b {
                for i in (1..shuffled.len()).rev() {
                    let j = crate::base::rng::index(&mut rng, i + 1);
                    shuffled.swap(i, j);
                }
                if adjusted_rand_index(&clusters, &shuffled) >= ari - 1e-12 {
                    at_least += 1;
                }
            }
            let p_value = (1 + at_least) as f64 / (1 + b) as f64;
            let mut counts = vec![vec![0usize; uses.len()]; c.k];
            for (&j, &u) in clusters.iter().zip(&use_of) {
                counts[j][u] += 1;
            }
            (
                Some(Agreement {
                    uses: uses.iter().map(|s| s.to_string()).collect(),
                    counts,
                    n: names.len(),
                    unknown_use: unknown,
                    adjusted_rand_index: ari,
                    p_value,
                    permutations: b,
                    seed: settings.agreement_seed,
                    at_chance: p_value > 0.05,
                }),
                None,
            )
        }
    };
    Ok(Fleet {
        dir: dir.to_path_buf(),
        grand,
        reservoirs,
        ignored,
        clustering,
        k_rule,
        agreement,
        agreement_note,
        covariance: settings.segment.irl.girl.covariance,
        segment: settings.segment.clone(),
        threads,
        seconds: started.elapsed().as_secs_f64(),
        cluster_seconds,
    })
}

/// The adjusted Rand index of two partitions given as labels (Hubert & Arabie 1985):
/// ARI = (Σ_ij C(n_ij, 2) − E)/(½[Σ_i C(a_i, 2) + Σ_j C(b_j, 2)] − E),
/// E = Σ_i C(a_i, 2) Σ_j C(b_j, 2)/C(n, 2), n_ij the contingency counts, a_i and b_j its
/// margins. 1 for identical partitions (also when both are all singletons or one group,
/// where the formula is 0/0), about 0 for independent ones, negative below chance.
///
/// ```
/// use regimewatch::studies::fleet::adjusted_rand_index;
///
/// assert_eq!(adjusted_rand_index(&[0, 0, 1, 1], &[5, 5, 7, 7]), 1.0);
/// assert!(adjusted_rand_index(&[0, 0, 1, 1], &[0, 1, 0, 1]) < 0.0);
/// ```
pub fn adjusted_rand_index(a: &[usize], b: &[usize]) -> f64 {
    let n = a.len().min(b.len());
    let c2 = |x: usize| (x * x.saturating_sub(1)) as f64 / 2.0;
    let mut pairs: std::collections::HashMap<(usize, usize), usize> = Default::default();
    let mut rows: std::collections::HashMap<usize, usize> = Default::default();
    let mut cols: std::collections::HashMap<usize, usize> = Default::default();
    for i in 0..n {
        *pairs.entry((a[i], b[i])).or_default() += 1;
        *rows.entry(a[i]).or_default() += 1;
        *cols.entry(b[i]).or_default() += 1;
    }
    let index: f64 = pairs.values().map(|&x| c2(x)).sum();
    let sa: f64 = rows.values().map(|&x| c2(x)).sum();
    let sb: f64 = cols.values().map(|&x| c2(x)).sum();
    let total = c2(n);
    if total == 0.0 {
        return 1.0;
    }
    let expected = sa * sb / total;
    let max = 0.5 * (sa + sb);
    if (max - expected).abs() < 1e-12 {
        return if (index - expected).abs() < 1e-12 {
            1.0
        } else {
            0.0
        };
    }
    (index - expected) / (max - expected)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adjusted_rand_index_matches_known_values() {
        // sklearn.metrics.adjusted_rand_score([0,0,1,1],[0,0,1,2]) = 0.5714285714285715
        let v = adjusted_rand_index(&[0, 0, 1, 1], &[0, 0, 1, 2]);
        assert!((v - 0.571_428_571_428_571_5).abs() < 1e-12, "{v}");
        // ([0,0,0,1,1,1],[0,0,1,1,2,2]) = 0.24242424242424246
        let v = adjusted_rand_index(&[0, 0, 0, 1, 1, 1], &[0, 0, 1, 1, 2, 2]);
        assert!((v - 0.242_424_242_424_242_46).abs() < 1e-12, "{v}");
        // Label names do not matter; symmetric.
        assert_eq!(
            adjusted_rand_index(&[3, 3, 9], &[1, 1, 0]),
            adjusted_rand_index(&[1, 1, 0], &[3, 3, 9])
        );
        assert_eq!(adjusted_rand_index(&[0, 1, 2], &[4, 5, 6]), 1.0);
    }
}

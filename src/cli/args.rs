//! Argument groups shared by several commands (flattened into each command's arguments).

use std::path::PathBuf;

use anyhow::Context;
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use regimewatch::cost::registry::CostKind;
use regimewatch::watch::watcher::WatcherSettings;
use regimewatch::Choice;

use regimewatch::como::pipeline::{FeatureScaling, DEFAULT_GAMMA as COMO_GAMMA};
use regimewatch::como::table::COLUMNS;
use regimewatch::como::{build_dataset, DailyTable, PipelineSettings};
use regimewatch::data::{self, ActionKind, Columns, Dataset, LoadOptions};
use regimewatch::fit::{IrlSettings, PolicyKind};
use regimewatch::girl::{self, CovarianceKind, Method};
use regimewatch::gradient::Baseline;
use regimewatch::policy::{
    Activation, ClassWeights, GaussianBcOptions, MlpBcOptions, SigmaRule, SoftmaxBcOptions,
};
use regimewatch::resops;

/// The value parser of a library [`Choice`]: exactly its names are accepted, and `--help`
/// lists them with their descriptions.
pub fn choice<T: Choice + Send + Sync>() -> impl TypedValueParser<Value = T> {
    let values = T::CHOICES
        .iter()
        .map(|&(_, name, help)| PossibleValue::new(name).help(help));
    PossibleValuesParser::new(values)
        .map(|name| T::from_name(&name).expect("clap accepts only the listed names"))
}

/// The value parser of a registered interval cost over episodes
/// ([`regimewatch::cost::registry`]): their names, with `extra` values of the command's own
/// (e.g. `both`) after them.
pub fn episode_cost(extra: &'static [(&'static str, &'static str)]) -> PossibleValuesParser {
    let costs = CostKind::over_episodes().map(|k| {
        let help = CostKind::CHOICES
            .iter()
            .find(|(v, _, _)| *v == k)
            .map_or("", |(_, _, h)| *h);
        PossibleValue::new(k.name()).help(help)
    });
    let extra = extra
        .iter()
        .map(|&(name, help)| PossibleValue::new(name).help(help));
    PossibleValuesParser::new(costs.chain(extra).collect::<Vec<_>>())
}

/// [`episode_cost`] without extra values, as a [`CostKind`].
pub fn episode_cost_kind() -> impl TypedValueParser<Value = CostKind> {
    episode_cost(&[])
        .map(|name| CostKind::from_name(&name).expect("clap accepts only the listed names"))
}

/// Where demonstrations come from and how to cut them into episodes.
#[derive(Debug, Clone, clap::Args)]
pub struct DataArgs {
    /// Demonstrations: a folder in the `.npy` layout (states.npy, actions.npy,
    /// reward_features.npy or rewards.npy, optional episodes.npy) or a CSV file.
    #[arg(long, value_name = "PATH")]
    pub data: Option<PathBuf>,
    /// A ResOpsUS daily reservoir file (`ResOpsUS_<id>.csv`): one episode per water year,
    /// labelled by the year it ends in; repairs and quality findings are warnings
    /// (docs/reservoirs.md).
    #[arg(long, value_name = "FILE", conflicts_with = "data")]
    pub resops: Option<PathBuf>,
    /// ResOpsUS: the GRanD table (columns `id`, `cap_mcm`) for the capacity checks [default:
    /// `reservoirs.csv` beside the file, if there is one].
    #[arg(long, value_name = "FILE", requires = "resops")]
    pub grand: Option<PathBuf>,
    /// ResOpsUS: every warning (repair or quality finding) is an error.
    #[arg(long, requires = "resops")]
    pub strict: bool,
    /// ResOpsUS: keep missing inflows and releases missing instead of reconstructing them by
    /// mass balance (storage change, the other flow and evaporation; docs/reservoirs.md).
    #[arg(long, requires = "resops")]
    pub no_reconstruction: bool,
    /// Episodes of this fixed number of steps (when there is no episode column/file).
    #[arg(long, value_name = "L")]
    pub episode_len: Option<usize>,
    /// Drop the steps left over after the last whole episode (as the paper does for Twitter).
    #[arg(long)]
    pub truncate: bool,
    /// Discount factor γ [default: 0.99; 0.9999 for a Lake Como daily table].
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Treat actions as discrete indices (integer `.npy` actions are discrete anyway).
    #[arg(long, conflicts_with = "continuous")]
    pub discrete: bool,
    /// Treat actions as continuous values.
    #[arg(long)]
    pub continuous: bool,
    /// CSV: the episode-id column.
    #[arg(long, value_name = "NAME")]
    pub episode_col: Option<String>,
    /// CSV: state columns (comma-separated names, or `prefix*`); default `s_*`.
    #[arg(long, value_name = "COLS")]
    pub state_cols: Option<String>,
    /// CSV: action columns (comma-separated names, or `prefix*`); default `action*`.
    #[arg(long, value_name = "COLS")]
    pub action_cols: Option<String>,
    /// CSV: feature columns (comma-separated names, or `prefix*`); default `phi_*`.
    #[arg(long, value_name = "COLS")]
    pub feature_cols: Option<String>,
    /// Feature names (comma-separated), for `.npy` data.
    #[arg(long, value_name = "NAMES")]
    pub feature_names: Option<String>,
}

/// γ when `--gamma` is not given (for a Lake Como table: [`regimewatch::como::pipeline::DEFAULT_GAMMA`]).
pub const DEFAULT_GAMMA: f64 = 0.99;

fn columns(spec: &str) -> Columns {
    match spec.strip_suffix('*') {
        Some(prefix) => Columns::prefix(prefix),
        None => Columns::names(spec.split(',').map(|s| s.trim().to_string())),
    }
}

impl DataArgs {
    /// The loader options these arguments describe.
    pub fn options(&self) -> LoadOptions {
        let mut o =
            LoadOptions::with_gamma(self.gamma.unwrap_or(DEFAULT_GAMMA)).truncate(self.truncate);
        o.episode_len = self.episode_len;
        o.actions = if self.discrete {
            ActionKind::Discrete
        } else if self.continuous {
            ActionKind::Continuous
        } else {
            ActionKind::Auto
        };
        if let Some(c) = &self.episode_col {
            o.csv.episode = Some(c.clone());
        }
        if let Some(c) = &self.state_cols {
            o.csv.states = columns(c);
        }
        if let Some(c) = &self.action_cols {
            o.csv.actions = columns(c);
        }
        if let Some(c) = &self.feature_cols {
            o.csv.features = columns(c);
        }
        if let Some(n) = &self.feature_names {
            o.feature_names = n.split(',').map(|s| s.trim().to_string()).collect();
        }
        o
    }

    /// Loads the dataset named by `--data` or `--resops` (whose warnings go to stderr).
    pub fn load(&self) -> anyhow::Result<Dataset> {
        if let Some(path) = &self.resops {
            return Ok(self.load_resops(path)?.dataset);
        }
        let path = self
            .data
            .as_ref()
            .context("no demonstrations given: pass --data PATH or --resops FILE")?;
        data::load(path, &self.options()).with_context(|| format!("loading {}", path.display()))
    }

    /// The demonstrations' path: `--data` or `--resops`.
    pub fn source(&self) -> Option<&std::path::Path> {
        self.data.as_deref().or(self.resops.as_deref())
    }

    /// Loads a ResOpsUS file (γ defaults to 0.9999), refusing the loader flags that do not
    /// apply to its fixed layout. Each warning is printed to stderr as it is also returned.
    pub fn load_resops(&self, path: &std::path::Path) -> anyhow::Result<resops::Reservoir> {
        self.refuse_layout_flags(path, "a ResOpsUS file: its episodes are the water years")?;
        load_resops(
            path,
            self.grand.clone(),
            self.strict,
            self.gamma,
            !self.no_reconstruction,
        )
    }

    /// Fails when a flag of the generic loaders is given for a fixed layout (`what` says
    /// which, and why).
    fn refuse_layout_flags(&self, path: &std::path::Path, what: &str) -> anyhow::Result<()> {
        let foreign = [
            ("--episode-len", self.episode_len.is_some()),
            ("--truncate", self.truncate),
            ("--discrete", self.discrete),
            ("--continuous", self.continuous),
            ("--episode-col", self.episode_col.is_some()),
            ("--state-cols", self.state_cols.is_some()),
            ("--action-cols", self.action_cols.is_some()),
            ("--feature-cols", self.feature_cols.is_some()),
            ("--feature-names", self.feature_names.is_some()),
        ];
        if let Some((flag, _)) = foreign.iter().find(|(_, given)| *given) {
            anyhow::bail!(
                "{flag} does not apply to {what} and its columns are fixed ({})",
                path.display()
            );
        }
        Ok(())
    }
}

/// The ResOpsUS reservoir embedded in the binary (`replay --resops` without a file): Nimrod
/// Lake, Arkansas (GRanD 1092), a copy of `fixtures/resopsus/ResOpsUS_1092.csv` (CC BY 4.0,
/// source and citation in its README).
pub const RESOPS_FIXTURE_NAME: &str = "fixtures/resopsus/ResOpsUS_1092.csv";
/// Its text.
pub const RESOPS_FIXTURE_CSV: &str = include_str!("../../fixtures/resopsus/ResOpsUS_1092.csv");

/// Loads a ResOpsUS file (`grand`: the GRanD table; `gamma` defaults to
/// [`resops::DEFAULT_GAMMA`]; `reconstruct`: missing inflow and release by mass balance); every
/// warning and a one-line summary go to stderr.
pub fn load_resops(
    path: &std::path::Path,
    grand: Option<PathBuf>,
    strict: bool,
    gamma: Option<f64>,
    reconstruct: bool,
) -> anyhow::Result<resops::Reservoir> {
    let settings = resops_settings(grand, strict, gamma, reconstruct);
    let r = resops::load(path, &settings)
        .with_context(|| format!("loading the ResOpsUS file {}", path.display()))?;
    report_resops(path, &r);
    Ok(r)
}

/// [`load_resops`] of the embedded reservoir ([`RESOPS_FIXTURE_NAME`]).
pub fn load_resops_fixture(
    grand: Option<PathBuf>,
    strict: bool,
    gamma: Option<f64>,
    reconstruct: bool,
) -> anyhow::Result<resops::Reservoir> {
    let path = std::path::Path::new(RESOPS_FIXTURE_NAME);
    let settings = resops_settings(grand, strict, gamma, reconstruct);
    let r = resops::load_text(path, RESOPS_FIXTURE_CSV, &settings)
        .with_context(|| format!("loading the embedded ResOpsUS file {RESOPS_FIXTURE_NAME}"))?;
    report_resops(path, &r);
    Ok(r)
}

fn resops_settings(
    grand: Option<PathBuf>,
    strict: bool,
    gamma: Option<f64>,
    reconstruct: bool,
) -> resops::ResopsSettings {
    resops::ResopsSettings {
        grand,
        strict,
        gamma: gamma.unwrap_or(resops::DEFAULT_GAMMA),
        reconstruct_inflow: reconstruct,
        reconstruct_outflow: reconstruct,
        ..Default::default()
    }
}

/// Every warning and a one-line summary of a loaded reservoir, to stderr.
fn report_resops(path: &std::path::Path, r: &resops::Reservoir) {
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    let s = &r.summary;
    let reconstructed: usize = s.reconstructed_inflow_days.iter().sum();
    let reconstructed_out: usize = s.reconstructed_outflow_days.iter().sum();
    eprintln!(
        "note: {}: {} water years kept ({}–{}), {} left out, {} warnings, {} inflow and {} \
         release days reconstructed by mass balance; BC R² {:.3}",
        path.display(),
        s.kept.len(),
        s.kept.first().copied().unwrap_or_default(),
        s.kept.last().copied().unwrap_or_default(),
        s.left_out.len(),
        r.warnings.len(),
        reconstructed,
        reconstructed_out,
        s.bc.r2.first().copied().unwrap_or(f64::NAN)
    );
}

/// True when `path` is a file whose first line names every column of the Como daily table.
pub fn is_como_table(path: &std::path::Path) -> bool {
    use std::io::BufRead as _;
    let Ok(file) = std::fs::File::open(path) else {
        return false;
    };
    let mut first = String::new();
    if std::io::BufReader::new(file).read_line(&mut first).is_err() {
        return false;
    }
    let names: Vec<&str> = first.trim().split(',').map(str::trim).collect();
    COLUMNS.iter().all(|c| names.contains(c))
}

impl DataArgs {
    /// Loads a Lake Como daily table at `path` as one episode per calendar year (γ defaults to
    /// 0.9999), refusing the loader flags that do not apply to its fixed layout.
    pub fn load_como(
        &self,
        path: &std::path::Path,
        feature_scaling: FeatureScaling,
    ) -> anyhow::Result<Dataset> {
        self.refuse_layout_flags(
            path,
            "a Lake Como daily table: its episodes are the calendar years",
        )?;
        let table = DailyTable::read_csv(path)?;
        let settings = PipelineSettings {
            gamma: self.gamma.unwrap_or(COMO_GAMMA),
            feature_scaling,
        };
        let what = path.display().to_string();
        Ok(build_dataset(&table, &what, settings)
            .with_context(|| format!("building the Lake Como episodes of {what}"))?
            .dataset)
    }
}

/// How Σ-GIRL is run: policy class, estimator, covariance, method.
#[derive(Debug, Clone, clap::Args)]
pub struct IrlArgs {
    /// Policy class of behavioural cloning.
    #[arg(long, value_parser = choice::<PolicyKind>(), default_value_t = PolicyKind::Auto)]
    pub policy: PolicyKind,
    /// IRL criterion.
    #[arg(long, value_parser = choice::<Method>(), default_value_t = Method::SigmaGirl)]
    pub method: Method,
    /// Covariance estimate of the per-episode Jacobians.
    #[arg(long, value_parser = choice::<CovarianceKind>(), default_value_t = CovarianceKind::default())]
    pub covariance: CovarianceKind,
    /// G(PO)MDP baseline.
    #[arg(long, value_parser = choice::<Baseline>(), default_value_t = Baseline::Optimal)]
    pub baseline: Baseline,
    /// Gaussian policy σ: a number, or `ml` for the maximum-likelihood estimate.
    #[arg(long, default_value = "1")]
    pub sigma: String,
    /// Gaussian BC ridge λ.
    #[arg(long, default_value_t = GaussianBcOptions::default().ridge)]
    pub ridge: f64,
    /// Softmax BC L2 strength.
    #[arg(long, default_value_t = SoftmaxBcOptions::default().l2)]
    pub l2: f64,
    /// Softmax BC class weights: `none`, `balanced`, or comma-separated numbers (also the MLP's).
    #[arg(long, default_value = "none")]
    pub class_weights: String,
    /// MLP policy: hidden units.
    #[arg(long, default_value_t = MlpBcOptions::default().hidden)]
    pub hidden: usize,
    /// MLP policy: hidden-layer activation.
    #[arg(long, value_parser = choice::<Activation>(), default_value_t = Activation::Tanh)]
    pub activation: Activation,
    /// MLP policy: L2 strength (default: the value of --l2).
    #[arg(long)]
    pub mlp_l2: Option<f64>,
    /// MLP policy: share of episodes held out for early stopping.
    #[arg(long, default_value_t = MlpBcOptions::default().holdout)]
    pub holdout: f64,
    /// MLP policy: L-BFGS iteration cap.
    #[arg(long, default_value_t = MlpBcOptions::default().max_iter)]
    pub mlp_max_iter: usize,
    /// MLP policy: seed of the initialisation and the held-out split.
    #[arg(long, default_value_t = MlpBcOptions::default().seed)]
    pub mlp_seed: u64,
}

impl IrlArgs {
    /// The pipeline settings these arguments describe.
    pub fn settings(&self) -> anyhow::Result<IrlSettings> {
        let sigma = if self.sigma == "ml" {
            SigmaRule::MaxLikelihood
        } else {
            let s: f64 = self
                .sigma
                .parse()
                .with_context(|| format!("--sigma {}: expected a number or `ml`", self.sigma))?;
            SigmaRule::Fixed(s)
        };
        let class_weights = match self.class_weights.as_str() {
            "none" => ClassWeights::None,
            "balanced" => ClassWeights::Balanced,
            list => ClassWeights::Given(
                list.split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .with_context(|| {
                        format!("--class-weights {list}: expected none, balanced or numbers")
                    })?,
            ),
        };
        let mlp = MlpBcOptions {
            hidden: self.hidden,
            activation: self.activation,
            l2: self.mlp_l2.unwrap_or(self.l2),
            class_weights: class_weights.clone(),
            sigma,
            max_iter: self.mlp_max_iter,
            holdout: self.holdout,
            seed: self.mlp_seed,
            ..Default::default()
        };
        let settings = IrlSettings {
            policy: self.policy,
            mlp,
            gaussian: GaussianBcOptions {
                ridge: self.ridge,
                sigma,
            },
            softmax: SoftmaxBcOptions {
                l2: self.l2,
                class_weights,
                ..Default::default()
            },
            baseline: self.baseline,
            filter_tol: regimewatch::fit::DEFAULT_FILTER_TOL,
            girl: girl::Settings::default()
                .method(self.method)
                .covariance(self.covariance),
        };
        // The library owns the ranges; checked here so a bad flag fails before any fit runs.
        settings.validate()?;
        Ok(settings)
    }
}

/// Weight intervals by the episode bootstrap (`fit`, `replay`).
#[derive(Debug, Clone, clap::Args)]
pub struct BootstrapArgs {
    /// Confidence level of the weight intervals.
    #[arg(long, default_value_t = regimewatch::fit::BootstrapSettings::default().confidence)]
    pub confidence: f64,
    /// Bootstrap replicates over whole episodes for the weight intervals (0: no intervals).
    #[arg(long, value_name = "B", default_value_t = regimewatch::fit::BootstrapSettings::default().replicates)]
    pub bootstrap: usize,
    /// Seed of the bootstrap resampling.
    #[arg(long, default_value_t = regimewatch::fit::BootstrapSettings::default().seed)]
    pub seed: u64,
}

impl BootstrapArgs {
    /// The bootstrap settings, `None` for `--bootstrap 0`; checked.
    pub fn settings(
        &self,
    ) -> anyhow::Result<Option<regimewatch::fit::uncertainty::BootstrapSettings>> {
        if self.bootstrap == 0 {
            return Ok(None);
        }
        let s = regimewatch::fit::uncertainty::BootstrapSettings {
            replicates: self.bootstrap,
            confidence: self.confidence,
            seed: self.seed,
            threads: 0,
        };
        s.validate()?;
        Ok(Some(s))
    }
}

/// The interval costs of a watcher and its confirmer, by their registry names
/// (`regimewatch::cost::registry`; `replay`, `monitor`, `bench latency`).
#[derive(Clone, Debug, clap::Args)]
pub struct WatchCostArgs {
    /// The interval cost the watcher searches.
    #[arg(long, value_name = "COST", value_parser = episode_cost_kind(),
          default_value_t = WatcherSettings::default().cost)]
    pub cost: CostKind,
    /// With `--penalty calibrated`: the interval cost the confirmer's permutation test runs on.
    #[arg(long, value_name = "COST", value_parser = episode_cost_kind(),
          default_value_t = WatcherSettings::default().confirm_cost)]
    pub confirm_cost: CostKind,
}

/// The confirmation of alarms (`replay`, `monitor`): the calibrated test after every episode
/// and the settle rule (docs/detection.md).
#[derive(Clone, Debug, clap::Args)]
pub struct ConfirmArgs {
    /// With `--penalty calibrated`: the largest acceptable probability α that a change-free
    /// history's test is significant.
    #[arg(long, default_value_t = regimewatch::search::ConfirmSettings::default().calibration.alarm_level)]
    pub alarm_level: f64,
    /// With `--penalty calibrated`: permutations per episode's test.
    #[arg(long, default_value_t = regimewatch::search::ConfirmSettings::default().calibration.permutations)]
    pub permutations: usize,
    /// With `--penalty calibrated`: consecutive significant episodes before a change is
    /// confirmed (and missing before it is withdrawn).
    #[arg(long, default_value_t = regimewatch::search::ConfirmSettings::default().settle)]
    pub settle: usize,
    /// With `--penalty calibrated`: how far (episodes) a change may move and stay the same.
    #[arg(long, default_value_t = regimewatch::search::ConfirmSettings::default().tolerance)]
    pub tolerance: usize,
    /// With `--penalty calibrated`: permute blocks of this many consecutive episodes (1: whole
    /// episodes).
    #[arg(long, default_value_t = regimewatch::search::ConfirmSettings::default().block)]
    pub block: usize,
}

impl ConfirmArgs {
    /// The confirmation settings with permutation seed `seed`, K and the minimum length; checked.
    pub fn settings(
        &self,
        seed: u64,
        max_regimes: usize,
        min_len: usize,
    ) -> anyhow::Result<regimewatch::search::ConfirmSettings> {
        let s = regimewatch::search::ConfirmSettings {
            max_regimes,
            min_len,
            calibration: regimewatch::search::CalibrationSettings {
                alarm_level: self.alarm_level,
                permutations: self.permutations,
                seed,
                threads: 0,
            },
            settle: self.settle,
            tolerance: self.tolerance,
            block: self.block,
            intervals: regimewatch::search::ChangeIntervalSettings {
                seed,
                ..Default::default()
            },
        };
        s.validate()?;
        Ok(s)
    }
}

/// `--penalty` of `replay` and `monitor`: `calibrated` (confirmed alarms; the watcher keeps the
/// knee as its provisional answer), `knee` (alias `auto`) or a fixed β. Returns the watcher's
/// penalty and whether confirmation is on.
pub fn watched_penalty(arg: &str) -> anyhow::Result<(regimewatch::search::PenaltyMode, bool)> {
    Ok(match arg {
        "calibrated" => (regimewatch::search::PenaltyMode::Auto, true),
        other => (other.parse()?, false),
    })
}

/// The dashboard (`--http ADDR`) of `monitor` and `replay` (docs/dashboard.md).
#[derive(Debug, Clone, clap::Args)]
pub struct HttpArgs {
    /// Serve the dashboard (pages, JSON API, server-sent events) at ADDR, e.g.
    /// `127.0.0.1:8080`. Any address that is not loopback needs `--token` or `--token-file`.
    #[arg(long, value_name = "ADDR")]
    pub http: Option<std::net::SocketAddr>,
    /// Every request must carry `Authorization: Bearer TOKEN` (≥ 16 characters). Prefer
    /// `--token-file`: a token on the command line is visible to other users of the machine.
    #[arg(
        long,
        value_name = "TOKEN",
        requires = "http",
        conflicts_with = "token_file"
    )]
    pub token: Option<String>,
    /// The token, read from the first line of FILE.
    #[arg(long, value_name = "FILE", requires = "http")]
    pub token_file: Option<PathBuf>,
    /// Requests per second allowed per client address (burst: twice as many).
    #[arg(long, value_name = "N", default_value_t = 50, requires = "http")]
    pub http_rate: u32,
    /// Event feeds (`/api/events`) open at once.
    #[arg(long, value_name = "N", default_value_t = 32, requires = "http")]
    pub http_subscribers: usize,
}

impl HttpArgs {
    /// The server settings, `None` without `--http`.
    pub fn settings(&self) -> anyhow::Result<Option<regimewatch::dashboard::ServerSettings>> {
        let Some(addr) = self.http else {
            return Ok(None);
        };
        let token = match (&self.token, &self.token_file) {
            (Some(t), _) => Some(t.clone()),
            (None, Some(path)) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("--token-file {}: cannot read it", path.display()))?;
                let line = text.lines().next().unwrap_or("").trim().to_string();
                anyhow::ensure!(
                    !line.is_empty(),
                    "--token-file {}: the first line is empty, expected the token",
                    path.display()
                );
                Some(line)
            }
            (None, None) => None,
        };
        let mut s = regimewatch::dashboard::ServerSettings::new(addr);
        s.token = token;
        s.requests_per_s = self.http_rate;
        s.burst = self.http_rate.saturating_mul(2);
        s.max_subscribers = self.http_subscribers;
        s.validate()?;
        Ok(Some(s))
    }

    /// Starts the hub and the server, and says where on stderr: `None` without `--http`.
    pub fn start(
        &self,
    ) -> anyhow::Result<
        Option<(
            regimewatch::dashboard::Server,
            regimewatch::dashboard::HubSender,
        )>,
    > {
        let Some(settings) = self.settings()? else {
            return Ok(None);
        };
        let (hub, sender) = regimewatch::dashboard::Hub::start();
        let server = regimewatch::dashboard::serve(hub, &settings)?;
        eprintln!(
            "dashboard: http://{}/{}",
            server.addr(),
            if settings.token.is_some() {
                " (every request needs `Authorization: Bearer TOKEN`)"
            } else {
                ""
            }
        );
        Ok(Some((server, sender)))
    }
}

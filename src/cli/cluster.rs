//! `regimewatch cluster`: MI-Σ-GIRL on many experts (argument parsing and wiring only).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};

use super::args::IrlArgs;
use regimewatch::cluster::{
    self, ClusterSettings, EmSettings, Expert, GroupCache, Init, Likelihood, Search,
};
use regimewatch::data::{self, LoadOptions};
use regimewatch::report::cluster::{self as report, ClusterReport, Source};
use regimewatch::resops;

/// Arguments of `regimewatch cluster`.
#[derive(Debug, clap::Args)]
pub struct ClusterArgs {
    /// An expert as NAME=PATH (repeat for each expert). PATH: demonstrations (a folder in the
    /// .npy layout or a .csv; a ResOpsUS daily file, recognised by its header naming date,
    /// storage, inflow and outflow, is one episode per water year as with `--resops`), or with
    /// --jacobians a Jacobians .npy of shape (n, d, q) or a folder holding jacobians.npy.
    #[arg(long = "expert", value_name = "NAME=PATH", required = true)]
    experts: Vec<String>,
    /// Number of intentions k.
    #[arg(long = "clusters", short = 'k')]
    clusters: usize,
    /// Also report the clustering loss for k = 1..=K (the paper's loss-vs-k curve).
    #[arg(long = "max-clusters")]
    max_clusters: Option<usize>,
    /// The PATHs are precomputed per-episode Jacobians.
    #[arg(long)]
    jacobians: bool,
    /// EM restarts.
    #[arg(long, default_value_t = EmSettings::default().restarts)]
    restarts: usize,
    /// Which search produces the partition: `auto` is exact when S(m, k) ≤ 1000 partitions,
    /// else EM (docs/cluster.md).
    #[arg(long, value_parser = super::args::choice::<Search>(), default_value_t = Search::Auto)]
    search: Search,
    /// Hard assignments in EM (classification EM).
    #[arg(long)]
    hard: bool,
    /// E-step likelihood: eq. 11 with priors α, or the authors' exp(−λ f).
    #[arg(long, value_parser = super::args::choice::<Likelihood>(), default_value_t = Likelihood::Eq11)]
    likelihood: Likelihood,
    /// λ of `--likelihood authors` (the authors used 0.5 for highway).
    #[arg(long, default_value_t = EmSettings::default().lambda)]
    lambda: f64,
    /// Restart seeding.
    #[arg(long, value_parser = super::args::choice::<Init>(), default_value_t = Init::Mixed)]
    init: Init,
    /// Each expert's IRL pipeline (the same flags as `fit`; `--covariance authors` to compare
    /// with published figures; the method must be Σ-GIRL).
    #[command(flatten)]
    irl: IrlArgs,
    /// Seed of every random choice.
    #[arg(long, default_value_t = EmSettings::default().seed)]
    seed: u64,
    /// EM iteration cap per restart.
    #[arg(long = "max-iter", default_value_t = EmSettings::default().max_iter)]
    max_iter: usize,
    /// EM stops when max |Δz| ≤ tol.
    #[arg(long, default_value_t = EmSettings::default().tol)]
    tol: f64,
    /// Fixed episode length (demonstrations without episode ids; e.g. 400 for highway, 20 for
    /// Twitter).
    #[arg(long = "episode-len")]
    episode_len: Option<usize>,
    /// Drop the rows after the last full episode (as the paper does for Twitter).
    #[arg(long)]
    truncate: bool,
    /// Discount γ of the G(PO)MDP Jacobians and feature expectations [default: 0.99; 0.9999
    /// for ResOpsUS experts].
    #[arg(long)]
    gamma: Option<f64>,
    /// ResOpsUS experts: the GRanD table (columns `id`, `cap_mcm`) for the capacity checks
    /// [default: `reservoirs.csv` beside each file, if there is one].
    #[arg(long, value_name = "FILE")]
    grand: Option<PathBuf>,
    /// ResOpsUS experts: every loader warning is an error.
    #[arg(long)]
    strict: bool,
    /// ResOpsUS: keep missing inflows and releases missing instead of reconstructing them by
    /// mass balance (storage change, the other flow and evaporation; docs/reservoirs.md).
    #[arg(long)]
    no_reconstruction: bool,
    /// Drop policy parameters whose Jacobian mean and std are within this of 0 for every
    /// feature.
    #[arg(long = "filter-tol", default_value_t = regimewatch::fit::DEFAULT_FILTER_TOL)]
    filter_tol: f64,
    /// Feature names for the report (comma-separated; default from the data, else phi0, …).
    #[arg(long = "feature-names")]
    feature_names: Option<String>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// One expert as loaded: its objective, the warnings of its data, the feature names its data
/// give.
type Built = (Expert, Vec<resops::Warning>, Option<Vec<String>>);

fn parse_expert(spec: &str) -> anyhow::Result<(String, PathBuf)> {
    let Some((name, path)) = spec.split_once('=') else {
        bail!("--expert `{spec}`: expected NAME=PATH");
    };
    let name = name.trim();
    if name.is_empty() || path.is_empty() {
        bail!("--expert `{spec}`: expected NAME=PATH with a non-empty name and path");
    }
    Ok((name.to_string(), PathBuf::from(path)))
}

/// Runs `regimewatch cluster`.
pub fn run(a: ClusterArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut specs = Vec::with_capacity(a.experts.len());
    for s in &a.experts {
        let (name, path) = parse_expert(s)?;
        if specs.iter().any(|(n, _): &(String, PathBuf)| *n == name) {
            bail!("--expert: the name `{name}` is given twice (names must be unique)");
        }
        specs.push((name, path));
    }
    let m = specs.len();
    if a.clusters == 0 || a.clusters > m {
        bail!(
            "--clusters {}: expected 1 ≤ k ≤ {m} (the number of experts)",
            a.clusters
        );
    }
    if let Some(kk) = a.max_clusters {
        if kk == 0 || kk > m {
            bail!("--max-clusters {kk}: expected 1 ≤ K ≤ {m} (the number of experts)");
        }
    }
    let settings = ClusterSettings {
        search: a.search,
        em: EmSettings {
            restarts: a.restarts,
            likelihood: a.likelihood,
            lambda: a.lambda,
            hard: a.hard,
            init: a.init,
            max_iter: a.max_iter,
            tol: a.tol,
            seed: a.seed,
            ..EmSettings::default()
        },
        ..ClusterSettings::default()
    };
    // The library owns the ranges (restarts ≥ 1, λ > 0, tol ≥ 0); checked before any expert
    // loads. Errors name the flag through `cli::flag_of`.
    settings.validate()?;
    let mut irl = a.irl.settings()?;
    irl.filter_tol = a.filter_tol;
    irl.girl.simplex = settings.simplex.clone();
    Expert::check_settings(&irl)?;
    let mut load =
        LoadOptions::with_gamma(a.gamma.unwrap_or(super::args::DEFAULT_GAMMA)).truncate(a.truncate);
    load.episode_len = a.episode_len;

    let mut experts: Vec<Expert> = Vec::with_capacity(m);
    let mut feature_names: Option<Vec<String>> = None;
    let mut warnings = Vec::with_capacity(m);
    let resops_given = specs
        .iter()
        .any(|(_, p)| !a.jacobians && resops::is_resops_file(p));
    if !resops_given && (a.grand.is_some() || a.strict) {
        bail!("--grand and --strict apply to ResOpsUS experts, and no --expert file is one");
    }
    // Each expert loads and builds its objective (own fit, search grid) independently: in
    // parallel, collected in the order given (the first error in that order is reported).
    let built = regimewatch::base::parallel::map(specs.len(), 0, |i| -> anyhow::Result<Built> {
        let (name, path) = &specs[i];
        if a.jacobians {
            let file = if path.is_dir() {
                path.join("jacobians.npy")
            } else {
                path.clone()
            };
            let jac = data::jacobians::load_jacobians(&file)?;
            let (jac, _) = jac
                .filter_zero_params(a.filter_tol)
                .with_context(|| format!("expert `{name}` ({})", file.display()))?;
            let mut e = Expert::from_jacobians(name, &jac, irl.girl.covariance, &settings.simplex)?;
            let mut names = None;
            // Feature expectations for the k-means baseline, when the folder also holds the
            // demonstrations and their episode length is known.
            if path.is_dir() && a.episode_len.is_some() && has_dataset(path) {
                let d = data::load(path, &load)?;
                names = Some(d.feature_names.clone());
                e.feature_expectations = Some(d.feature_expectations());
            }
            Ok((e, Vec::new(), names))
        } else if resops::is_resops_file(path) {
            let r = super::args::load_resops(
                path,
                a.grand.clone(),
                a.strict,
                a.gamma,
                !a.no_reconstruction,
            )
            .with_context(|| format!("expert `{name}`"))?;
            let e = Expert::from_demonstrations(name, &r.dataset, &irl)
                .with_context(|| format!("expert `{name}` ({})", path.display()))?;
            Ok((e, r.warnings, Some(r.dataset.feature_names.clone())))
        } else {
            let d = data::load(path, &load)?;
            let e = Expert::from_demonstrations(name, &d, &irl)
                .with_context(|| format!("expert `{name}` ({})", path.display()))?;
            Ok((e, Vec::new(), Some(d.feature_names.clone())))
        }
    });
    for ((name, _), b) in specs.iter().zip(built) {
        let (e, w, names) = b?;
        if let Some(n) = names {
            feature_names.get_or_insert(n);
        }
        warnings.push((name.clone(), w));
        experts.push(e);
    }
    let q = experts[0].n_features();
    let feature_names = match &a.feature_names {
        Some(s) => {
            let v: Vec<String> = s.split(',').map(|x| x.trim().to_string()).collect();
            if v.len() != q {
                bail!("--feature-names: {} names for {q} features", v.len());
            }
            v
        }
        None => feature_names.unwrap_or_else(|| (0..q).map(|v| format!("phi{v}")).collect()),
    };
    let mut cache = GroupCache::new();
    let clustering = cluster::cluster_with_cache(&experts, a.clusters, &settings, &mut cache)?;
    let curve = match a.max_clusters {
        Some(kk) => Some(cluster::loss_curve(&experts, kk, &settings, &mut cache)?),
        None => None,
    };
    let baseline =
        cluster::kmeans_baseline(&experts, a.clusters, a.seed, &settings.simplex, &mut cache)?;
    let rep = ClusterReport {
        clustering: &clustering,
        experts: experts.iter().map(Into::into).collect(),
        feature_names,
        covariance: irl.girl.covariance,
        source: if a.jacobians {
            Source::Jacobians
        } else {
            Source::Demonstrations
        },
        curve,
        baseline,
        warnings,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report::json(&rep))?);
    } else {
        print!("{}", report::text(&rep));
        use std::io::Write as _;
        std::io::stdout().flush()?;
        eprintln!("({:.2} s)", started.elapsed().as_secs_f64());
    }
    Ok(())
}

fn has_dataset(dir: &Path) -> bool {
    dir.join("states.npy").exists() && dir.join("actions.npy").exists()
}

//! `regimewatch fit`: Σ-GIRL (or GIRL) on one dataset or on precomputed Jacobians.

use std::path::PathBuf;

use anyhow::Context;

use super::args::{BootstrapArgs, DataArgs, IrlArgs};
use regimewatch::data::jacobians::load_jacobians;
use regimewatch::fit::uncertainty;
use regimewatch::{fit, report};

/// Arguments of `regimewatch fit`.
#[derive(Debug, clap::Args)]
pub struct FitArgs {
    #[command(flatten)]
    data: DataArgs,
    #[command(flatten)]
    irl: IrlArgs,
    /// Precomputed per-episode Jacobians, `.npy` of shape (n_episodes, d, q): skips BC.
    #[arg(long, value_name = "FILE.npy", conflicts_with_all = ["data", "resops"])]
    jacobians: Option<PathBuf>,
    #[command(flatten)]
    bootstrap: BootstrapArgs,
    /// Print exactly one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch fit`.
pub fn run(args: FitArgs) -> anyhow::Result<()> {
    let settings = args.irl.settings()?;
    let bootstrap = args.bootstrap.settings()?;
    // The episodes' labels and the loader's warnings (ResOpsUS), for the JSON output.
    let mut provenance: Option<(Vec<String>, Vec<regimewatch::resops::Warning>)> = None;
    let result = match &args.jacobians {
        Some(path) => {
            let jac =
                load_jacobians(path).with_context(|| format!("loading {}", path.display()))?;
            let names = args
                .data
                .feature_names
                .as_deref()
                .map(|n| n.split(',').map(|s| s.trim().to_string()).collect())
                .unwrap_or_default();
            let mut r = fit::fit_jacobians(&jac, names, &settings)
                .with_context(|| format!("Σ-GIRL on {}", path.display()))?;
            if let Some(b) = &bootstrap {
                r.uncertainty = Some(
                    uncertainty::bootstrap_jacobians(&jac, &settings, b)
                        .with_context(|| format!("bootstrap of {}", path.display()))?,
                );
            }
            r
        }
        None => {
            let (data, warnings) = match (&args.data.data, &args.data.resops) {
                (_, Some(path)) => {
                    let r = args.data.load_resops(path)?;
                    (r.dataset, r.warnings)
                }
                (Some(_), None) => (args.data.load()?, Vec::new()),
                (None, None) => anyhow::bail!(
                    "nothing to fit: pass --data PATH (demonstrations), --resops FILE or \
                     --jacobians FILE.npy"
                ),
            };
            provenance = Some((data.labels.clone(), warnings));
            let mut r = fit::fit_dataset(&data, &settings)?;
            if let Some(b) = &bootstrap {
                r.uncertainty = Some(
                    uncertainty::bootstrap_episodes(&data.episodes, data.gamma, &settings, b)
                        .context("bootstrap of the episodes")?,
                );
            }
            r
        }
    };
    if args.json {
        let mut v = report::fit::to_json(&result);
        if let Some((labels, warnings)) = provenance {
            v["labels"] = serde_json::json!(labels);
            v["warnings"] = serde_json::to_value(warnings)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", report::fit::to_table(&result));
    }
    Ok(())
}

//! `regimewatch fit`: Σ-GIRL (or GIRL) on one dataset or on precomputed Jacobians.

use std::path::PathBuf;

use anyhow::Context;

use super::args::{DataArgs, IrlArgs};
use regimewatch::data::jacobians::load_jacobians;
use regimewatch::{fit, report};

/// Arguments of `regimewatch fit`.
#[derive(Debug, clap::Args)]
pub struct FitArgs {
    #[command(flatten)]
    data: DataArgs,
    #[command(flatten)]
    irl: IrlArgs,
    /// Precomputed per-episode Jacobians, `.npy` of shape (n_episodes, d, q): skips BC.
    #[arg(long, value_name = "FILE.npy", conflicts_with = "data")]
    jacobians: Option<PathBuf>,
    /// Print exactly one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch fit`.
pub fn run(args: FitArgs) -> anyhow::Result<()> {
    let settings = args.irl.settings()?;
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
            fit::fit_jacobians(&jac, names, &settings.girl)
                .with_context(|| format!("Σ-GIRL on {}", path.display()))?
        }
        None => {
            anyhow::ensure!(
                args.data.data.is_some(),
                "nothing to fit: pass --data PATH (demonstrations) or --jacobians FILE.npy"
            );
            let data = args.data.load()?;
            fit::fit_dataset(&data, &settings)?
        }
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report::fit::to_json(&result))?
        );
    } else {
        print!("{}", report::fit::to_table(&result));
    }
    Ok(())
}

//! `regimewatch fit` (being built).

/// Arguments of `regimewatch fit`.
#[derive(Debug, clap::Args)]
pub struct FitArgs {}

/// Runs `regimewatch fit`.
pub fn run(_args: FitArgs) -> anyhow::Result<()> {
    anyhow::bail!("`fit` is not built yet")
}

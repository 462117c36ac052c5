//! `regimewatch cluster` (being built).

/// Arguments of `regimewatch cluster`.
#[derive(Debug, clap::Args)]
pub struct ClusterArgs {}

/// Runs `regimewatch cluster`.
pub fn run(_args: ClusterArgs) -> anyhow::Result<()> {
    anyhow::bail!("`cluster` is not built yet")
}

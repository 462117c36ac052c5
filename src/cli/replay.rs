//! `regimewatch replay` (being built).

/// Arguments of `regimewatch replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {}

/// Runs `regimewatch replay`.
pub fn run(_args: ReplayArgs) -> anyhow::Result<()> {
    anyhow::bail!("`replay` is not built yet")
}

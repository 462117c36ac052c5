//! `regimewatch simulate` (being built).

/// Arguments of `regimewatch simulate`.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {}

/// Runs `regimewatch simulate`.
pub fn run(_args: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("`simulate` is not built yet")
}

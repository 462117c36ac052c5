//! `regimewatch monitor` (being built).

/// Arguments of `regimewatch monitor`.
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {}

/// Runs `regimewatch monitor`.
pub fn run(_args: MonitorArgs) -> anyhow::Result<()> {
    anyhow::bail!("`monitor` is not built yet")
}

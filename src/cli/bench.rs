//! `regimewatch bench` (being built).

/// Arguments of `regimewatch bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {}

/// Runs `regimewatch bench`.
pub fn run(_args: BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("`bench` is not built yet")
}

//! `regimewatch feed` (being built).

/// Arguments of `regimewatch feed`.
#[derive(Debug, clap::Args)]
pub struct FeedArgs {}

/// Runs `regimewatch feed`.
pub fn run(_args: FeedArgs) -> anyhow::Result<()> {
    anyhow::bail!("`feed` is not built yet")
}

//! `regimewatch segment` (being built).

/// Arguments of `regimewatch segment`.
#[derive(Debug, clap::Args)]
pub struct SegmentArgs {}

/// Runs `regimewatch segment`.
pub fn run(_args: SegmentArgs) -> anyhow::Result<()> {
    anyhow::bail!("`segment` is not built yet")
}

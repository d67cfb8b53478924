//! `dovetail ins …` (issue 6): under construction.
#[derive(Debug, clap::Subcommand)]
pub enum InsCommand {
    /// Eigenvalues and periods of the error model.
    Modes,
}
pub fn run(_c: &InsCommand) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail ins` is not built yet")
}

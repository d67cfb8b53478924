//! `dovetail kf …`: placeholder during construction.
use clap::Subcommand;
#[derive(Debug, Subcommand)]
pub enum KfCommand {
    Validate,
}
pub fn run(_c: &KfCommand) -> anyhow::Result<i32> {
    Ok(0)
}

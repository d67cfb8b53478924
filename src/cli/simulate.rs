//! `dovetail simulate`: under construction.
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {}
pub fn run(_a: &SimulateArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail simulate` is not built yet")
}

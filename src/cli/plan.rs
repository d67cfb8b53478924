//! `dovetail plan`: under construction.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {}
pub fn run(_a: &PlanArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail plan` is not built yet")
}

//! `dovetail inspect`: under construction.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {}
pub fn run(_a: &InspectArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail inspect` is not built yet")
}

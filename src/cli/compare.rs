//! `dovetail compare`: under construction.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {}
pub fn run(_a: &CompareArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail compare` is not built yet")
}

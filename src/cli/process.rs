//! `dovetail process`: under construction.
#[derive(Debug, clap::Args)]
pub struct ProcessArgs {}
pub fn run(_a: &ProcessArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail process` is not built yet")
}

//! `dovetail georef`: under construction.
#[derive(Debug, clap::Args)]
pub struct GeorefArgs {}
pub fn run(_a: &GeorefArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail georef` is not built yet")
}

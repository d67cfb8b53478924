//! `dovetail study`: under construction.
#[derive(Debug, clap::Args)]
pub struct StudyArgs {}
pub fn run(_a: &StudyArgs) -> anyhow::Result<i32> {
    anyhow::bail!("`dovetail study` is not built yet")
}

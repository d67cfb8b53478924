//! Writers for what people and other tools read: atomic files, number formats, plots (PNG and
//! SVG), the QC report (checks, map, HTML pages).
//! Must not: compute results (they arrive finished), or leave a half-written file behind.

pub(crate) mod atomic;
pub(crate) mod html;
pub(crate) mod map;
pub(crate) mod plot;
pub(crate) mod qc;
pub(crate) mod report;
mod report_raw;
mod report_tables;
pub(crate) mod sawtooth;
pub(crate) mod text;
pub mod trajectory;

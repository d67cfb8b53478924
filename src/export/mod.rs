//! Writers for what people and other tools read: atomic files, number formats, plots (PNG and
//! SVG), the QC report (checks, map, HTML pages).
//! Must not: compute results (they arrive finished), or leave a half-written file behind.

pub mod atomic;
pub mod html;
pub mod map;
pub mod plot;
pub mod qc;
pub mod report;
mod report_tables;
pub mod sawtooth;
pub mod text;
pub mod trajectory;

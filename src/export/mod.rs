//! Writers for what people and other tools read: atomic files, number formats, PNG plots.
//! Must not: compute results (they arrive finished), or leave a half-written file behind.

pub mod atomic;
pub mod plot;
pub mod report;
pub mod sawtooth;
pub mod text;
pub mod trajectory;

//! Writers for what people and other tools read: atomic files, number formats, PNG plots.
//! Must not: compute results (they arrive finished), or leave a half-written file behind.

pub(crate) mod atomic;
pub(crate) mod plot;
pub(crate) mod report;
pub(crate) mod sawtooth;
pub(crate) mod text;
pub mod trajectory;

//! The integration tests: one binary, a module per area (STYLE.md).

mod support;

mod kf;
mod tape;
mod plan;
mod ins;
mod study;
mod pipeline;
mod sim;
mod smooth;
mod georef;

//! The integration tests: one binary, a module per area (STYLE.md).

// The library's errors are large values on purpose (see src/lib.rs); the tests return them.
#![allow(clippy::result_large_err)]

mod support;

mod browser;
mod evaluate;
mod external;
mod frames;
mod georef;
mod golden;
mod import;
mod ins;
mod kf;
mod metadata_fuzz;
mod pipeline;
mod plan;
mod raw;
mod robust;
mod sim;
mod smooth;
mod study;
mod tape;

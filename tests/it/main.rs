//! The integration tests: one binary, a module per area (STYLE.md).

mod support;

mod browser;
mod external;
mod georef;
mod golden;
mod ins;
mod kf;
mod pipeline;
mod plan;
mod robust;
mod sim;
mod smooth;
mod study;
mod tape;

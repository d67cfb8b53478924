//! `dovetail kf validate`: the seed briefing's four test cases of known solution and its
//! testability coverage matrix, every cell a real check with the numbers behind it.
//!
//! The rows are the briefing's, in its order and words; the columns its four cases; a cell the
//! briefing left blank stays blank. Rows the briefing did not have but dovetail also checks
//! (closed form vs. Padé vs. Taylor, the 10,000-run Monte Carlo, augmentation of controllable
//! blocks, smoother ≤ filter) follow as extensions. The cases are read from the committed
//! model files under `sample-data/kf/`, compiled in, so `validate` needs no files.
//! Must not: print (the CLI formats the result), or compare against numbers it computed itself
//! by the same code path — every expectation is a closed form or an independent method.

mod cases;
mod concert;
mod numerics;
mod sampling;
mod spectral;

use serde::Serialize;
use serde_json::Value;

pub use cases::case_model;

/// One cell of the coverage matrix.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub case: usize,
    pub pass: bool,
    /// One line a person reads.
    pub detail: String,
    /// The numbers behind it.
    pub numbers: Value,
}

/// One row: a function of the software and its checked cells.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub function: &'static str,
    pub cells: Vec<Cell>,
}

/// The whole validation.
#[derive(Debug, Clone, Serialize)]
pub struct Validation {
    /// The briefing's testability coverage matrix.
    pub matrix: Vec<Row>,
    /// Checks dovetail adds.
    pub extensions: Vec<Row>,
    pub passed: usize,
    pub failed: usize,
}

impl Validation {
    /// True when every cell passed.
    pub fn all_pass(&self) -> bool {
        self.failed == 0
    }
}

/// A cell from a check's outcome; a check that errors is a failed cell carrying the error.
pub(crate) fn cell(case: usize, outcome: Result<(bool, String, Value), super::KfError>) -> Cell {
    match outcome {
        Ok((pass, detail, numbers)) => Cell { case, pass, detail, numbers },
        Err(e) => Cell { case, pass: false, detail: format!("error: {e}"), numbers: Value::Null },
    }
}

/// Relative difference max|a − b| / max|b| of two real matrices.
pub(crate) fn rel_diff(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> f64 {
    let scale = b.amax().max(f64::MIN_POSITIVE);
    (a - b).amax() / scale
}

/// Runs every check.
pub fn validate() -> Validation {
    let matrix = vec![
        numerics::transition_pade(),
        numerics::transition_second_method(),
        numerics::process_noise(),
        numerics::steady_mean(),
        numerics::steady_covariance(),
        numerics::definiteness_nondiagonal(),
        numerics::definiteness_diagonal(),
        sampling::process_noise_rng(),
        sampling::measurement_noise_rng(),
        sampling::recursion(),
        sampling::seed_handling(),
        sampling::stable_samples(),
        sampling::unstable_samples(),
        concert::at_a_glance(),
        concert::complex_identical(),
        spectral::spectral_estimation(),
    ];
    let extensions = vec![
        numerics::three_methods_agree(),
        sampling::monte_carlo_covariance(),
        numerics::augmentation(),
        concert::smoother_below_filter(),
    ];
    let all = matrix.iter().chain(&extensions).flat_map(|r| &r.cells);
    let passed = all.clone().filter(|c| c.pass).count();
    let failed = all.filter(|c| !c.pass).count();
    Validation { matrix, extensions, passed, failed }
}

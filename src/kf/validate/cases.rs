//! The briefing's four test cases, compiled in from `sample-data/kf/case*.toml`.
//! Must not: hold numbers of its own (the model files are the one source).

use std::path::Path;

use crate::kf::model::Model;

/// (file name, text) of cases 1–4.
pub const CASE_FILES: [(&str, &str); 4] = [
    ("sample-data/kf/case1.toml", include_str!("../../../sample-data/kf/case1.toml")),
    ("sample-data/kf/case2.toml", include_str!("../../../sample-data/kf/case2.toml")),
    ("sample-data/kf/case3.toml", include_str!("../../../sample-data/kf/case3.toml")),
    ("sample-data/kf/case4.toml", include_str!("../../../sample-data/kf/case4.toml")),
];

/// Case `k` (1-based) as a parsed model.
pub fn case_model(k: usize) -> Model {
    let (name, text) = CASE_FILES[k - 1];
    Model::parse(text, false, Path::new(name)).unwrap_or_else(|e| panic!("committed case {k} must parse: {e}"))
}

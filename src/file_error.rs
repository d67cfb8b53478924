//! The one error of a configuration file (a model, plan, study, scenario or pipeline file):
//! it could not be read, it is not what its format says (TOML syntax, an unknown key, a wrong
//! type), or a value is out of range. Each names the file; the detail names the key.
//! Must not: know which file kind it is about beyond what the detail says.

use std::path::PathBuf;

/// A configuration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot read {path}: {detail}")]
    Read { path: PathBuf, detail: String },
    #[error("{path}: {detail}")]
    Syntax { path: PathBuf, detail: String },
    #[error("{path}: {detail}")]
    Invalid { path: PathBuf, detail: String },
}

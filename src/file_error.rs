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

impl FileError {
    /// The message with the caller's name of the file kind before the path — "cannot read plan
    /// file p.toml: …", "scenario file s.toml: `key`: …" — for an error enum that names its
    /// files (it renders this instead of wrapping the error as its source, so a chain printed
    /// with `{:#}` says it once).
    pub fn with_kind(&self, kind: &str) -> String {
        match self {
            FileError::Read { path, detail } => format!("cannot read {kind} {}: {detail}", path.display()),
            FileError::Syntax { path, detail } | FileError::Invalid { path, detail } => {
                format!("{kind} {}: {detail}", path.display())
            }
        }
    }

    /// A value out of range: `key` and what is wrong with it, as "`key`: message".
    pub fn invalid(path: &std::path::Path, key: &str, message: impl std::fmt::Display) -> FileError {
        FileError::Invalid { path: path.to_path_buf(), detail: format!("`{key}`: {message}") }
    }
}

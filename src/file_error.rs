//! The one error of a configuration file (a model, parameter, plan, study, scenario or
//! pipeline file): it could not be read, it is not what its format says (TOML or JSON syntax,
//! an unknown key, a wrong type), or a value is out of range. Each names the kind of file and
//! the file; the detail names the key, the entry and what to do.
//! Must not: hold the I/O error as a source (its text is in the message, once).

use std::fmt::Display;
use std::path::PathBuf;

/// A configuration file that cannot be used. `kind` says which (`"pipeline file"`,
/// `"model file"`, …) and starts the message.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("cannot read {kind} {}: {detail}", path.display())]
    Read { kind: &'static str, path: PathBuf, detail: String },
    #[error("{kind} {}: {detail}", path.display())]
    Syntax { kind: &'static str, path: PathBuf, detail: String },
    #[error("{kind} {}: {detail}", path.display())]
    Invalid { kind: &'static str, path: PathBuf, detail: String },
}

impl FileError {
    /// The file could not be read.
    pub fn read(kind: &'static str, path: impl Into<PathBuf>, error: impl Display) -> Self {
        FileError::Read { kind, path: path.into(), detail: error.to_string() }
    }

    /// The parser's message (its trailing newline trimmed).
    pub fn syntax(kind: &'static str, path: impl Into<PathBuf>, error: impl Display) -> Self {
        FileError::Syntax { kind, path: path.into(), detail: error.to_string().trim_end().to_string() }
    }

    /// A value that is out of range or inconsistent: `detail` names the key.
    pub fn invalid(kind: &'static str, path: impl Into<PathBuf>, detail: impl Into<String>) -> Self {
        FileError::Invalid { kind, path: path.into(), detail: detail.into() }
    }

    /// The file it is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            FileError::Read { path, .. } | FileError::Syntax { path, .. } | FileError::Invalid { path, .. } => path,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_kind_the_file_and_the_detail_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let e = FileError::read("pipeline file", "a/b.toml", &io);
        assert_eq!(e.to_string(), "cannot read pipeline file a/b.toml: No such file");
        assert!(std::error::Error::source(&e).is_none());
        let e = FileError::syntax("model file", "m.toml", "expected `=`\n");
        assert_eq!(e.to_string(), "model file m.toml: expected `=`");
        let e = FileError::invalid("study file", "s.toml", "`ins.variants` is empty");
        assert_eq!(e.to_string(), "study file s.toml: `ins.variants` is empty");
        assert_eq!(e.path(), std::path::Path::new("s.toml"));
    }
}

//! Per-tape manifests: what went in (content hashes of the tape and every other input, a hash of
//! the effective parameters, the dovetail version) and what came out (the hash of every output
//! file, and its size). A tape whose manifest still matches is skipped on a rerun: its inputs
//! are re-hashed every time; its outputs are checked for presence and size (a rerun stays a
//! small fraction of the first run even when the strips are gigabytes), or re-hashed with
//! `--verify`.
//! Must not: trust a file's name or time stamp for its content; hashes are SHA-256 of the bytes.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::PipelineError;

/// The manifest of one tape's outputs (`manifest.json` in its folder).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    pub dovetail_version: String,
    /// Hash of the effective parameters (the pipeline file's settings, without its paths).
    pub params_sha256: String,
    /// Input name → content hash (the tape, the survey, the DEM, the model parameters, truth).
    pub inputs: BTreeMap<String, String>,
    /// Output file (relative to the tape's folder) → content hash.
    pub outputs: BTreeMap<String, String>,
    /// Output file → size in bytes (absent in manifests of earlier versions: then the outputs
    /// are re-hashed).
    #[serde(default)]
    pub output_bytes: BTreeMap<String, u64>,
}

impl Manifest {
    /// Whether `other` describes the same inputs, parameters and version.
    pub fn same_inputs(&self, other: &Manifest) -> bool {
        self.dovetail_version == other.dovetail_version
            && self.params_sha256 == other.params_sha256
            && self.inputs == other.inputs
    }

    /// Reads `manifest.json` from a tape folder, if there is a readable one.
    pub fn read(dir: &Path) -> Option<Manifest> {
        let text = std::fs::read_to_string(dir.join("manifest.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// True when every output listed is present with its recorded size — or, with `verify` (or
    /// no sizes recorded), with its recorded hash.
    pub fn outputs_intact(&self, dir: &Path, verify: bool) -> bool {
        if verify || self.output_bytes.len() != self.outputs.len() {
            return self.outputs.iter().all(|(name, hash)| file_sha256(&dir.join(name)).is_ok_and(|h| &h == hash));
        }
        self.output_bytes.iter().all(|(name, &bytes)| {
            self.outputs.contains_key(name) && std::fs::metadata(dir.join(name)).is_ok_and(|m| m.len() == bytes)
        })
    }
}

/// SHA-256 of a file's bytes, hex (`crate::hash`), the I/O error naming the file.
pub fn file_sha256(path: &Path) -> Result<String, PipelineError> {
    crate::hash::file_sha256(path).map_err(PipelineError::io(path))
}

pub use crate::hash::bytes_sha256;

/// Per output file (relative name): its SHA-256, and its size in bytes.
pub type HashesAndSizes = (BTreeMap<String, String>, BTreeMap<String, u64>);

/// Hashes and sizes of every file under `dir` (relative names, sorted), skipping
/// `manifest.json`.
pub fn output_hashes(dir: &Path) -> Result<HashesAndSizes, PipelineError> {
    let mut out = BTreeMap::new();
    let mut sizes = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).map_err(PipelineError::io(&d))? {
            let entry = entry.map_err(PipelineError::io(&d))?;
            let p = entry.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap_or(&p).to_string_lossy().into_owned();
                if rel != "manifest.json" {
                    let bytes = entry.metadata().map_err(PipelineError::io(&p))?.len();
                    out.insert(rel.clone(), file_sha256(&p)?);
                    sizes.insert(rel, bytes);
                }
            }
        }
    }
    Ok((out, sizes))
}

//! Model files of the `dovetail kf` contract (`../shared/contracts/kf.md`): TOML or JSON by
//! extension, one schema, matrices as lists of rows, entries as numbers or complex literals
//! (`"0.34-0.22j"`, `i` or `j`).
//!
//! Parsing is strict: unknown keys, wrong shapes, non-finite numbers, asymmetric or
//! indefinite covariances are errors that name the file, the key and the entry. A model with
//! one complex entry is complex; [`Model::system`] hands it out in either scalar type (a
//! complex model refuses to become real). Must not: guess a missing matrix that changes the
//! answer (only G = I and x0 = 0 have defaults, as the contract says).

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;

use super::definite::{asymmetry, definiteness, HERMITIAN_TOL};
use super::discretize::{discretize, transition};
use super::expm::Method;
use super::scalar::{Scalar, C64};
use super::KfError;

/// An error in a model file: which file, which key, which entry, and what is wrong.
pub type ModelError = crate::FileError;

/// The kind of file in [`ModelError`]'s messages.
const KIND: &str = "model file";

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Entry {
    Number(f64),
    Text(String),
}

type RawMatrix = Vec<Vec<Entry>>;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
// The keys are the contract's matrix names (F, G, Qc, H, R, P0: shared/contracts/kf.md).
#[allow(non_snake_case)]
struct RawModel {
    dt: Option<f64>,
    F: Option<RawMatrix>,
    phi: Option<RawMatrix>,
    G: Option<RawMatrix>,
    Qc: Option<RawMatrix>,
    Qd: Option<RawMatrix>,
    H: Option<RawMatrix>,
    R: Option<RawMatrix>,
    x0: Option<Vec<Entry>>,
    P0: Option<RawMatrix>,
    P0_diag: Option<Vec<Entry>>,
}

/// Continuous or discrete dynamics, as the file gave them.
#[derive(Debug, Clone)]
pub enum Dynamics<T: Scalar> {
    /// `F`: ẋ = F x + G w.
    Continuous(DMatrix<T>),
    /// `phi`: x(k+1) = Φ x(k) + w(k).
    Discrete(DMatrix<T>),
}

/// A validated model, in scalar type `T`.
#[derive(Debug, Clone)]
pub struct System<T: Scalar> {
    pub dt_s: f64,
    pub dynamics: Dynamics<T>,
    pub g: DMatrix<T>,
    pub qc: Option<DMatrix<T>>,
    pub qd: Option<DMatrix<T>>,
    pub h: Option<DMatrix<T>>,
    pub r: Option<DMatrix<T>>,
    pub x0: DVector<T>,
    pub p0: Option<DMatrix<T>>,
}

/// The discrete system a filter or a simulation runs on.
#[derive(Debug, Clone)]
pub struct Discrete<T: Scalar> {
    pub dt_s: f64,
    pub phi: DMatrix<T>,
    pub qd: DMatrix<T>,
    pub h: DMatrix<T>,
    pub r: DMatrix<T>,
}

/// A parsed model file.
#[derive(Debug, Clone)]
pub struct Model {
    pub file: PathBuf,
    /// True when any entry has a non-zero imaginary part.
    pub complex: bool,
    system: System<C64>,
}

impl Model {
    /// Reads and validates a model file (`.toml` or `.json`).
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::read(KIND, path, e))?;
        let json = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("json"));
        Model::parse(&text, json, path)
    }

    /// Parses model text; `json` picks the syntax, `path` is only used in messages.
    pub fn parse(text: &str, json: bool, path: &Path) -> Result<Model, ModelError> {
        let file = path.to_path_buf();
        let raw: RawModel = if json {
            serde_json::from_str(text).map_err(|e| ModelError::syntax(KIND, &file, e))?
        } else {
            toml::from_str(text).map_err(|e| ModelError::syntax(KIND, &file, e))?
        };
        Validator { file }.validate(raw)
    }

    /// The model in scalar type `T`: `f64` only if the model is real.
    pub fn system<T: Scalar>(&self) -> Result<System<T>, KfError> {
        if self.complex && !T::IS_COMPLEX {
            return Err(KfError::Method(format!(
                "{} has complex entries; it runs in complex arithmetic only",
                self.file.display()
            )));
        }
        let cv = |m: &DMatrix<C64>| m.map(|v| T::from_parts(v.re, v.im).expect("checked real"));
        let s = &self.system;
        Ok(System {
            dt_s: s.dt_s,
            dynamics: match &s.dynamics {
                Dynamics::Continuous(f) => Dynamics::Continuous(cv(f)),
                Dynamics::Discrete(p) => Dynamics::Discrete(cv(p)),
            },
            g: cv(&s.g),
            qc: s.qc.as_ref().map(cv),
            qd: s.qd.as_ref().map(cv),
            h: s.h.as_ref().map(cv),
            r: s.r.as_ref().map(cv),
            x0: s.x0.map(|v| T::from_parts(v.re, v.im).expect("checked real")),
            p0: s.p0.as_ref().map(cv),
        })
    }

    /// State dimension n.
    pub fn n(&self) -> usize {
        self.system.x0.len()
    }

    /// Measurement dimension m (0 without `H`).
    pub fn m(&self) -> usize {
        self.system.h.as_ref().map_or(0, |h| h.nrows())
    }

    /// Step Δ in seconds.
    pub fn dt_s(&self) -> f64 {
        self.system.dt_s
    }

    /// True for a model given by `F` (continuous time).
    pub fn is_continuous(&self) -> bool {
        matches!(self.system.dynamics, Dynamics::Continuous(_))
    }
}

impl<T: Scalar> System<T> {
    /// Φ by `method` (the given Φ for a discrete model).
    pub fn phi(&self, method: Method) -> Result<DMatrix<T>, KfError> {
        match &self.dynamics {
            Dynamics::Continuous(f) => transition(f, self.dt_s, method),
            Dynamics::Discrete(p) => Ok(p.clone()),
        }
    }

    /// Φ and Qd: `Qd` from the file if given, else Van Loan (or the closed form) from F, G, Qc.
    pub fn discretized(&self, method: Method) -> Result<(DMatrix<T>, DMatrix<T>), KfError> {
        match (&self.dynamics, &self.qd, &self.qc) {
            (Dynamics::Continuous(f), qd, Some(qc)) => {
                let d = discretize(f, &self.g, qc, self.dt_s, method)?;
                Ok((d.phi, qd.clone().unwrap_or(d.qd)))
            }
            (dynamics, Some(qd), _) => {
                let phi = match dynamics {
                    Dynamics::Continuous(f) => transition(f, self.dt_s, method)?,
                    Dynamics::Discrete(p) => p.clone(),
                };
                Ok((phi, qd.clone()))
            }
            (Dynamics::Continuous(_), None, None) => Err(KfError::Missing("`Qc` (or `Qd`), the process noise".into())),
            (Dynamics::Discrete(_), None, _) => {
                Err(KfError::Missing("`Qd`, which a model given by `phi` needs".into()))
            }
        }
    }

    /// The discrete system with its measurement model, for filtering and simulation.
    pub fn discrete(&self, method: Method) -> Result<Discrete<T>, KfError> {
        let (phi, qd) = self.discretized(method)?;
        let h = self.h.clone().ok_or_else(|| KfError::Missing("`H`, the observation matrix".into()))?;
        let r = self.r.clone().ok_or_else(|| KfError::Missing("`R`, the measurement noise covariance".into()))?;
        Ok(Discrete { dt_s: self.dt_s, phi, qd, h, r })
    }

    /// The initial covariance, required by `run` and `simulate`.
    pub fn p0(&self) -> Result<&DMatrix<T>, KfError> {
        self.p0.as_ref().ok_or_else(|| KfError::Missing("`P0` (or `P0_diag`), the initial covariance".into()))
    }
}

/// Parses one entry: a number, or a string holding a real or complex literal.
pub fn parse_entry(text: &str) -> Option<C64> {
    let s: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    if s.is_empty() {
        return None;
    }
    let lower = s.to_ascii_lowercase();
    if lower.contains("nan") || lower.contains("inf") {
        return None;
    }
    let Some(body) = s.strip_suffix(['j', 'i', 'J', 'I']) else {
        // A real literal, or a ratio "a/b" (an extension: exact thirds like "1/3").
        if let Some((num, den)) = s.split_once('/') {
            let (num, den) = (num.parse::<f64>().ok()?, den.parse::<f64>().ok()?);
            return (den != 0.0).then(|| C64::new(num / den, 0.0));
        }
        return s.parse::<f64>().ok().map(|re| C64::new(re, 0.0));
    };
    // Split "a±b" at the last sign that is not the first character and not an exponent sign.
    let bytes = body.as_bytes();
    let split = (1..bytes.len())
        .rev()
        .find(|&i| (bytes[i] == b'+' || bytes[i] == b'-') && !matches!(bytes[i - 1], b'e' | b'E'));
    let imag = |t: &str| -> Option<f64> {
        match t {
            "" | "+" => Some(1.0),
            "-" => Some(-1.0),
            _ => t.parse::<f64>().ok(),
        }
    };
    match split {
        Some(i) => Some(C64::new(body[..i].parse::<f64>().ok()?, imag(&body[i..])?)),
        None => Some(C64::new(0.0, imag(body)?)),
    }
}

struct Validator {
    file: PathBuf,
}

impl Validator {
    fn invalid(&self, key: &'static str, entry: String, what: impl Into<String>) -> ModelError {
        ModelError::invalid(KIND, &self.file, format!("`{key}`{entry}: {}", what.into()))
    }

    fn entry(&self, key: &'static str, at: String, e: &Entry) -> Result<C64, ModelError> {
        let v = match e {
            Entry::Number(x) => C64::new(*x, 0.0),
            Entry::Text(t) => parse_entry(t).ok_or_else(|| {
                self.invalid(
                    key,
                    at.clone(),
                    format!("{t:?} is not a number, a ratio like \"1/3\" or a complex literal like \"0.34-0.22j\""),
                )
            })?,
        };
        if !(v.re.is_finite() && v.im.is_finite()) {
            return Err(self.invalid(key, at, format!("{} is not finite", fmt_c(v))));
        }
        Ok(v)
    }

    fn matrix(
        &self,
        key: &'static str,
        raw: &RawMatrix,
        rows: Option<usize>,
        cols: Option<usize>,
        why: &str,
    ) -> Result<DMatrix<C64>, ModelError> {
        if raw.is_empty() {
            return Err(self.invalid(key, String::new(), "is empty; give a list of rows"));
        }
        if let Some(r) = rows {
            if raw.len() != r {
                return Err(self.invalid(key, String::new(), format!("has {} rows, expected {r} ({why})", raw.len())));
            }
        }
        let c = cols.unwrap_or(raw[0].len());
        let mut m = DMatrix::<C64>::zeros(raw.len(), c);
        for (i, row) in raw.iter().enumerate() {
            if row.len() != c {
                return Err(self.invalid(
                    key,
                    format!("[{i}]"),
                    format!("row {i} has {} entries, expected {c} ({why})", row.len()),
                ));
            }
            for (j, e) in row.iter().enumerate() {
                m[(i, j)] = self.entry(key, format!("[{i}][{j}]"), e)?;
            }
        }
        Ok(m)
    }

    fn vector(&self, key: &'static str, raw: &[Entry], len: usize, why: &str) -> Result<DVector<C64>, ModelError> {
        if raw.len() != len {
            return Err(self.invalid(key, String::new(), format!("has {} entries, expected {len} ({why})", raw.len())));
        }
        let mut v = DVector::<C64>::zeros(len);
        for (i, e) in raw.iter().enumerate() {
            v[i] = self.entry(key, format!("[{i}]"), e)?;
        }
        Ok(v)
    }

    /// A covariance must be Hermitian with a real diagonal and positive semidefinite.
    fn covariance(&self, key: &'static str, m: &DMatrix<C64>) -> Result<(), ModelError> {
        let n = m.nrows();
        if asymmetry(m) > HERMITIAN_TOL {
            for i in 0..n {
                for j in i + 1..n {
                    if (m[(i, j)] - m[(j, i)].conj()).norm()
                        > HERMITIAN_TOL * m.iter().map(|v| v.norm()).fold(0.0, f64::max)
                    {
                        return Err(self.invalid(
                            key,
                            format!("[{i}][{j}]"),
                            format!(
                                "is {} but [{j}][{i}] is {}: a covariance must be symmetric (Hermitian)",
                                fmt_c(m[(i, j)]),
                                fmt_c(m[(j, i)])
                            ),
                        ));
                    }
                }
            }
        }
        for i in 0..n {
            if m[(i, i)].im != 0.0 {
                return Err(self.invalid(key, format!("[{i}][{i}]"), "a covariance's diagonal must be real"));
            }
            if m[(i, i)].re < 0.0 {
                return Err(self.invalid(
                    key,
                    format!("[{i}][{i}]"),
                    format!("is {}: a variance cannot be negative", m[(i, i)].re),
                ));
            }
        }
        let d = definiteness(m);
        if !d.positive_semidefinite {
            return Err(self.invalid(
                key,
                String::new(),
                format!(
                    "is not positive semidefinite: smallest eigenvalue {:+.6e} (tolerance {:.1e}); check the off-diagonal entries",
                    d.min_eigenvalue, d.tolerance
                ),
            ));
        }
        Ok(())
    }

    fn validate(&self, raw: RawModel) -> Result<Model, ModelError> {
        let missing = |what: &str| ModelError::invalid(KIND, &self.file, what);
        let dynamics = match (&raw.F, &raw.phi) {
            (Some(_), Some(_)) => {
                return Err(self.invalid("phi", String::new(), "give `F` (continuous) or `phi` (discrete), not both"))
            }
            (None, None) => {
                return Err(missing(
                    "no dynamics: give `F` (continuous-time system matrix) or `phi` (transition matrix)",
                ))
            }
            (Some(f), None) => Dynamics::Continuous(self.matrix("F", f, Some(f.len()), Some(f.len()), "F is n×n")?),
            (None, Some(p)) => Dynamics::Discrete(self.matrix("phi", p, Some(p.len()), Some(p.len()), "phi is n×n")?),
        };
        let n = match &dynamics {
            Dynamics::Continuous(f) | Dynamics::Discrete(f) => f.nrows(),
        };
        let dt_s = match (raw.dt, &dynamics) {
            (Some(dt), _) if dt.is_finite() && dt > 0.0 => dt,
            (Some(dt), _) => {
                return Err(self.invalid(
                    "dt",
                    String::new(),
                    format!("is {dt}; the step must be a positive number of seconds"),
                ))
            }
            (None, Dynamics::Discrete(_)) => 1.0,
            (None, Dynamics::Continuous(_)) => {
                return Err(missing("no `dt`: a continuous model (`F`) needs the step Δ in seconds"))
            }
        };
        let g = match &raw.G {
            Some(g) => self.matrix("G", g, Some(n), None, "G is n×p")?,
            None => DMatrix::identity(n, n),
        };
        let p = g.ncols();
        let qc = raw
            .Qc
            .as_ref()
            .map(|q| self.matrix("Qc", q, Some(p), Some(p), "Qc is p×p, p = columns of G"))
            .transpose()?;
        if let Some(q) = &qc {
            self.covariance("Qc", q)?;
        }
        if qc.is_some() && matches!(dynamics, Dynamics::Discrete(_)) {
            return Err(self.invalid("Qc", String::new(), "a continuous intensity needs `F`; with `phi` give `Qd`"));
        }
        let qd = raw.Qd.as_ref().map(|q| self.matrix("Qd", q, Some(n), Some(n), "Qd is n×n")).transpose()?;
        if let Some(q) = &qd {
            self.covariance("Qd", q)?;
        }
        let h = raw.H.as_ref().map(|h| self.matrix("H", h, None, Some(n), "H is m×n")).transpose()?;
        let m = h.as_ref().map_or(0, |h| h.nrows());
        let r = raw.R.as_ref().map(|r| self.matrix("R", r, Some(m), Some(m), "R is m×m, m = rows of H")).transpose()?;
        match (&h, &r) {
            (Some(_), None) => return Err(missing("`H` is given without `R`, its measurement noise covariance")),
            (None, Some(_)) => return Err(missing("`R` is given without `H`, the observation matrix")),
            _ => {}
        }
        if let Some(r) = &r {
            self.covariance("R", r)?;
        }
        let x0 = match &raw.x0 {
            Some(v) => self.vector("x0", v, n, "x0 has n entries")?,
            None => DVector::zeros(n),
        };
        let p0 = match (&raw.P0, &raw.P0_diag) {
            (Some(_), Some(_)) => {
                return Err(self.invalid("P0_diag", String::new(), "give `P0` or `P0_diag`, not both"))
            }
            (Some(pm), None) => Some(self.matrix("P0", pm, Some(n), Some(n), "P0 is n×n")?),
            (None, Some(d)) => Some(DMatrix::from_diagonal(&self.vector("P0_diag", d, n, "P0_diag has n entries")?)),
            (None, None) => None,
        };
        if let Some(pm) = &p0 {
            self.covariance(if raw.P0.is_some() { "P0" } else { "P0_diag" }, pm)?;
        }
        let any_complex = |m: &DMatrix<C64>| m.iter().any(|v| v.im != 0.0);
        let complex = [
            Some(match &dynamics {
                Dynamics::Continuous(f) | Dynamics::Discrete(f) => f,
            }),
            Some(&g),
            qc.as_ref(),
            qd.as_ref(),
            h.as_ref(),
            r.as_ref(),
            p0.as_ref(),
        ]
        .into_iter()
        .flatten()
        .any(any_complex)
            || x0.iter().any(|v| v.im != 0.0);
        Ok(Model { file: self.file.clone(), complex, system: System { dt_s, dynamics, g, qc, qd, h, r, x0, p0 } })
    }
}

fn fmt_c(v: C64) -> String {
    if v.im == 0.0 {
        format!("{}", v.re)
    } else {
        format!("{}{:+}j", v.re, v.im)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn complex_literals() {
        assert_eq!(parse_entry("0.34-0.22j"), Some(C64::new(0.34, -0.22)));
        assert_eq!(parse_entry("-0.75"), Some(C64::new(-0.75, 0.0)));
        assert_eq!(parse_entry("1e-3+2E-4i"), Some(C64::new(1e-3, 2e-4)));
        assert_eq!(parse_entry("-j"), Some(C64::new(0.0, -1.0)));
        assert_eq!(parse_entry("2.5j"), Some(C64::new(0.0, 2.5)));
        assert_eq!(parse_entry("nan"), None);
        assert_eq!(parse_entry("1+"), None);
        assert_eq!(parse_entry("abc"), None);
        assert_eq!(parse_entry("-1/3"), Some(C64::new(-1.0 / 3.0, 0.0)));
        assert_eq!(parse_entry("1/0"), None);
    }
}

//! Number formats for people and for machines.
//!
//! People read the briefing's scientific notation `+1.2345678E+00` (its package's "+X.XXE+XX",
//! widened to 8 significant digits). Machines read JSON with round-trip precision (serde_json
//! prints the shortest string that parses back to the same f64), complex numbers as `[re, im]`.
//! Must not: round a number that goes into JSON.

use nalgebra::{DMatrix, DVector};
use serde_json::{json, Value};

use crate::kf::scalar::Scalar;

/// `+1.2345678E+00`: sign, 8 significant digits, signed two-digit (or wider) exponent.
pub fn sci(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x:>14}");
    }
    let s = format!("{:.7E}", x.abs());
    let (mant, exp) = s.split_once('E').expect("E format");
    let e: i32 = exp.parse().expect("exponent");
    let sign = if x.is_sign_negative() && x != 0.0 { '-' } else { '+' };
    format!("{sign}{mant}E{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
}

/// A scalar in scientific notation; complex as `re+imj`.
pub fn sci_scalar<T: Scalar>(v: T) -> String {
    let (re, im) = v.parts();
    if T::IS_COMPLEX {
        format!("{}{}j", sci(re), sci(im))
    } else {
        sci(re)
    }
}

/// A matrix as aligned rows of scientific notation, each row indented by `indent`.
pub fn sci_matrix<T: Scalar>(m: &DMatrix<T>, indent: &str) -> String {
    let mut out = String::new();
    for i in 0..m.nrows() {
        out.push_str(indent);
        let row: Vec<String> = (0..m.ncols()).map(|j| sci_scalar(m[(i, j)])).collect();
        out.push_str(&row.join("  "));
        out.push('\n');
    }
    out
}

/// A scalar as JSON: a number, or `[re, im]` for complex scalars.
pub fn json_scalar<T: Scalar>(v: T) -> Value {
    let (re, im) = v.parts();
    if T::IS_COMPLEX {
        json!([re, im])
    } else {
        json!(re)
    }
}

/// A matrix as JSON: a list of rows.
pub fn json_matrix<T: Scalar>(m: &DMatrix<T>) -> Value {
    Value::Array(
        (0..m.nrows()).map(|i| Value::Array((0..m.ncols()).map(|j| json_scalar(m[(i, j)])).collect())).collect(),
    )
}

/// A vector as JSON: a list.
pub fn json_vector<T: Scalar>(v: &DVector<T>) -> Value {
    Value::Array(v.iter().map(|x| json_scalar(*x)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn briefing_notation() {
        assert_eq!(sci(1.0), "+1.0000000E+00");
        assert_eq!(sci(-0.066_368_401_897_595_16), "-6.6368402E-02");
        assert_eq!(sci(1.5e-8), "+1.5000000E-08");
        assert_eq!(sci(0.0), "+0.0000000E+00");
        assert_eq!(sci(6.02e123), "+6.0200000E+123");
    }

    #[test]
    fn json_round_trips() {
        let x = 0.1 + 0.2;
        let v = json_scalar(x);
        let back: f64 = serde_json::from_str(&v.to_string()).unwrap();
        assert_eq!(back.to_bits(), x.to_bits());
    }
}

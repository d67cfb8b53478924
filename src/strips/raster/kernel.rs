//! The resampling of one output cell: the quad of four neighbouring raw samples split into two
//! triangles, the barycentric image coordinate (line, sample) of a cell centre inside one, and
//! the DN there by the chosen kernel (nearest, bilinear, Catmull-Rom cubic), from a window of
//! consecutive lines.
//! Must not: read a sample outside the window it is given (lines clamp to its ends).

use super::LineData;

/// The resampling kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Resampling {
    #[default]
    Nearest,
    Bilinear,
    Cubic,
}

impl crate::choice::Choice for Resampling {
    const ALL: &'static [(Self, &'static str)] =
        &[(Resampling::Nearest, "nearest"), (Resampling::Bilinear, "bilinear"), (Resampling::Cubic, "cubic")];
}

/// Rounds a coordinate that is at least −0.5 to the nearest integer (halves up): `f64::round`
/// without the library call.
pub(super) fn round_nonneg(x: f64) -> i64 {
    (x + 0.5) as i64
}

fn cubic_weights(t: f64) -> [f64; 4] {
    // Catmull-Rom (Keys, a = −0.5).
    let a = -0.5;
    let w = |x: f64| {
        let x = x.abs();
        if x <= 1.0 {
            (a + 2.0) * x * x * x - (a + 3.0) * x * x + 1.0
        } else if x < 2.0 {
            a * x * x * x - 5.0 * a * x * x + 8.0 * a * x - 4.0 * a
        } else {
            0.0
        }
    };
    [w(1.0 + t), w(t), w(1.0 - t), w(2.0 - t)]
}

/// A quad of four neighbouring ground points, corners in (line, sample) order 0: (a, s),
/// 1: (a, s+1), 2: (a+1, s+1), 3: (a+1, s), split along its diagonal 0–2 into the triangles
/// (0, 1, 2) and (0, 2, 3): the barycentric coordinates of a point from precomputed edge terms
/// (w1 = (x − x0)·a1 + (y − y0)·b1, w2 = (x − x0)·a2 + (y − y0)·b2, divided by the determinant),
/// and from them the image coordinate.
pub(super) struct Quad {
    p0: (f64, f64),
    /// The edge terms of each triangle, and whether it is not degenerate.
    halves: [[f64; 4]; 2],
    ok: [bool; 2],
}

impl Quad {
    pub(super) fn new(p0: (f64, f64), p1: (f64, f64), p2: (f64, f64), p3: (f64, f64)) -> Self {
        let terms = |p1: (f64, f64), p2: (f64, f64)| {
            let det = (p1.0 - p0.0) * (p2.1 - p0.1) - (p2.0 - p0.0) * (p1.1 - p0.1);
            let inv = 1.0 / det;
            ([(p2.1 - p0.1) * inv, -(p2.0 - p0.0) * inv, -(p1.1 - p0.1) * inv, (p1.0 - p0.0) * inv], det.abs() >= 1e-12)
        };
        let ((h0, ok0), (h1, ok1)) = (terms(p1, p2), terms(p2, p3));
        Quad { p0, halves: [h0, h1], ok: [ok0, ok1] }
    }

    /// The interpolated image coordinate (line, sample offsets, within [0, 1] up to the inside
    /// test's tolerance) at (x, y), from the first triangle that holds the point.
    pub(super) fn image_at(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (dx, dy) = (x - self.p0.0, y - self.p0.1);
        // Both halves evaluated, then chosen (no branch to mispredict between them).
        let [a1, b1, a2, b2] = self.halves[0];
        let [c1, d1, c2, d2] = self.halves[1];
        let (w1, w2) = (dx * a1 + dy * b1, dx * a2 + dy * b2);
        let (u1, u2) = (dx * c1 + dy * d1, dx * c2 + dy * d2);
        let first = self.ok[0] & (1.0 - w1 - w2 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9);
        let second = self.ok[1] & (1.0 - u1 - u2 >= -1e-9) & (u1 >= -1e-9) & (u2 >= -1e-9);
        // Corner image coordinates: (0, 0), (0, 1), (1, 1) in the first half, (0, 0), (1, 1),
        // (1, 0) in the second.
        let (tl, ts) = if first { (w2, w1 + w2) } else { (u1 + u2, u1) };
        (first | second).then_some((tl, ts))
    }
}

/// The DN at a fractional image coordinate (line, sample index units, centres at integers)
/// from a window of consecutive lines; lines outside it clamp to its ends.
pub(super) fn resample(window: &[LineData], pixels: usize, resampling: Resampling, fl: f64, fs: f64) -> u16 {
    let n = pixels as i64;
    let (first, last) = (window[0].line, window[window.len() - 1].line);
    let dn_at = |l: i64, s: i64| -> Option<f64> {
        let s = s.clamp(0, n - 1) as usize;
        let d = window.get((l.clamp(first, last) - first) as usize)?;
        Some(f64::from(d.dn[s]))
    };
    let value = match resampling {
        Resampling::Nearest => dn_at(round_nonneg(fl), round_nonneg(fs)),
        Resampling::Bilinear => {
            let (l0, s0) = (fl.floor(), fs.floor());
            let (tl, ts) = (fl - l0, fs - s0);
            let (l0, s0) = (l0 as i64, s0 as i64);
            (|| {
                let a = dn_at(l0, s0)? * (1.0 - ts) + dn_at(l0, s0 + 1)? * ts;
                let b = dn_at(l0 + 1, s0)? * (1.0 - ts) + dn_at(l0 + 1, s0 + 1)? * ts;
                Some(a * (1.0 - tl) + b * tl)
            })()
        }
        Resampling::Cubic => {
            let (l0, s0) = (fl.floor(), fs.floor());
            let (wl, ws) = (cubic_weights(fl - l0), cubic_weights(fs - s0));
            let (l0, s0) = (l0 as i64, s0 as i64);
            (|| {
                let mut acc = 0.0;
                for (i, wli) in wl.iter().enumerate() {
                    let mut row = 0.0;
                    for (j, wsj) in ws.iter().enumerate() {
                        row += wsj * dn_at(l0 - 1 + i as i64, s0 - 1 + j as i64)?;
                    }
                    acc += wli * row;
                }
                Some(acc)
            })()
        }
    };
    value.map(|v| round_nonneg(v.clamp(1.0, 65535.0)) as u16).unwrap_or(0)
}

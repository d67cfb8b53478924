//! Saturated blobs in the scan lines, found line by line as the lines stream past: a blob is
//! a set of runs of saturated samples (DN ≥ saturation) connected from line to line. Each run
//! is a chord of the disc; its ends are placed to sub-pixel precision from the partly lit
//! neighbours (a neighbour that is not saturated is covered by less than a third, so its
//! coverage is (DN − background)/(3·(saturation − background)); with no lit neighbour the edge
//! is put a third of a sample inside the saturated run). A blob keeps the raw samples around it
//! (its window, with the partly lit line before and after) for the disc fit of
//! [`super::retro`].
//! Must not: hold more than the open blobs and the previous line, or keep a blob narrower than
//! 2 samples or cut by the swath edge or the recording's start or end.

/// A run of saturated samples in one line, with sub-pixel chord ends (continuous sample
/// coordinates).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chord {
    pub(crate) line: usize,
    pub(crate) left: f64,
    pub(crate) right: f64,
}

/// Samples kept beyond a run on either side: the partly lit neighbour, then background.
pub(crate) const WINDOW_MARGIN: usize = 4;

/// The raw DN of one line around a blob: samples `first_sample..first_sample + dn.len()`.
#[derive(Debug, Clone)]
pub(crate) struct WindowLine {
    pub(crate) line: usize,
    pub(crate) first_sample: usize,
    pub(crate) dn: Vec<u16>,
}

impl WindowLine {
    fn cut(line: usize, dn: &[u16], span: (usize, usize)) -> Self {
        let a = span.0.saturating_sub(WINDOW_MARGIN);
        let b = (span.1 + WINDOW_MARGIN).min(dn.len());
        // A span beyond a shorter line (lines of one tape have one length) gives an empty cut.
        let a = a.min(b);
        WindowLine { line, first_sample: a, dn: dn[a..b].to_vec() }
    }
}

/// A blob being grown or finished: its chords and the raw samples around it, including the
/// partly lit line before and after.
#[derive(Debug, Clone, Default)]
pub struct Blob {
    pub(crate) chords: Vec<Chord>,
    pub(crate) window: Vec<WindowLine>,
    last_line: usize,
    last_span: (usize, usize),
    /// The blob touches the first or last line of a recording: the disc is cut along track.
    cut: bool,
}

/// Finds saturated blobs line by line, holding only the blobs still open and the previous line.
#[derive(Debug, Default)]
pub struct BlobTracker {
    open: Vec<Blob>,
    done: Vec<Blob>,
    previous: Option<(usize, Vec<u16>)>,
    saturation_dn: u16,
}

fn background(dn: &[u16], s: usize, sat: u16) -> f64 {
    // Median of a few samples beyond the partly lit neighbour, unsaturated only.
    let mut v: Vec<u16> = (s.saturating_sub(4)..(s + 5).min(dn.len())).map(|i| dn[i]).filter(|&d| d < sat).collect();
    v.sort_unstable();
    v.get(v.len() / 2).map(|&d| f64::from(d)).unwrap_or(0.0)
}

impl Blob {
    /// The first tape line the blob touches with a saturated run.
    pub fn first_line(&self) -> usize {
        self.chords.first().map_or(0, |c| c.line)
    }
}

impl BlobTracker {
    pub fn new(saturation_dn: u16) -> Self {
        BlobTracker { saturation_dn, ..Default::default() }
    }

    /// Feeds line `line` (tape line index).
    pub fn push(&mut self, line: usize, dn: &[u16]) {
        let sat = self.saturation_dn;
        let mut s = 0;
        let mut runs = Vec::new();
        while s < dn.len() {
            if dn[s] >= sat {
                let a = s;
                while s < dn.len() && dn[s] >= sat {
                    s += 1;
                }
                runs.push((a, s)); // [a, s)
            } else {
                s += 1;
            }
        }
        let cover = |i: Option<usize>, away: isize| -> f64 {
            let Some(i) = i.filter(|&i| i < dn.len()) else { return 1.0 / 3.0 };
            let far = (i as isize + 2 * away).clamp(0, dn.len() as isize - 1) as usize;
            let bg = background(dn, far, sat);
            let f = (f64::from(dn[i]) - bg) / (3.0 * (f64::from(sat) - bg).max(1.0));
            if f > 0.02 {
                -f.min(1.0 / 3.0)
            } else {
                1.0 / 3.0
            }
        };
        let mut still_open = Vec::new();
        let mut taken = vec![false; self.open.len()];
        for &(a, b) in &runs {
            // Chord ends: positive offsets move inwards, negative outwards (lit neighbour).
            let left = a as f64 + cover(a.checked_sub(1), -1);
            let right = b as f64 - cover(Some(b), 1);
            let chord = Chord { line, left, right };
            let hit =
                self.open.iter().enumerate().find(|(k, o)| {
                    !taken[*k] && o.last_line + 1 == line && a < o.last_span.1 + 1 && o.last_span.0 < b + 1
                });
            let mut blob = match hit {
                Some((k, o)) => {
                    taken[k] = true;
                    o.clone()
                }
                None => {
                    let mut blob = Blob::default();
                    match self.previous.as_ref().filter(|(p, _)| p + 1 == line) {
                        Some((p, prev)) => blob.window.push(WindowLine::cut(*p, prev, (a, b))),
                        None => blob.cut = true,
                    }
                    blob
                }
            };
            blob.chords.push(chord);
            blob.window.push(WindowLine::cut(line, dn, (a, b)));
            blob.last_line = line;
            blob.last_span = (a, b);
            still_open.push(blob);
        }
        for (k, mut o) in self.open.drain(..).enumerate() {
            if !taken[k] {
                if o.last_line + 1 == line {
                    o.window.push(WindowLine::cut(line, dn, o.last_span));
                }
                self.done.push(o);
            }
        }
        self.open = still_open;
        match self.previous.as_mut() {
            Some((p, prev)) if prev.len() == dn.len() => {
                *p = line;
                prev.copy_from_slice(dn);
            }
            _ => self.previous = Some((line, dn.to_vec())),
        }
    }

    /// Closes every blob (the recording pauses or ends here) and returns those at least 2
    /// samples wide that lie whole inside the swath of `pixels` samples and inside the
    /// recording (a disc cut by the swath edge or the row's first or last line has a biased
    /// centroid).
    pub fn finish(&mut self, pixels: usize) -> Vec<Blob> {
        self.open.iter_mut().for_each(|b| b.cut = true);
        self.done.append(&mut self.open);
        self.previous = None;
        std::mem::take(&mut self.done)
            .into_iter()
            .filter(|b| !b.cut)
            .filter(|b| b.chords.iter().any(|c| c.right - c.left >= 1.3))
            .filter(|b| b.chords.iter().all(|c| c.left > 1.0 && c.right < pixels as f64 - 1.0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blob_runs() {
        let mut t = BlobTracker::new(4000);
        let bg = vec![1000u16; 20];
        t.push(0, &bg);
        let mut l = bg.clone();
        l[8..11].fill(4000);
        t.push(1, &l);
        t.push(2, &l);
        t.push(3, &bg);
        let blobs = t.finish(20);
        assert_eq!(blobs.len(), 1);
        assert_eq!(blobs[0].chords.len(), 2);
        // No lit neighbours: the chord is put a third of a sample inside [8, 11).
        assert!((blobs[0].chords[0].left - 8.0 - 1.0 / 3.0).abs() < 1e-12);
    }
}

//! The layout of a tape's scan lines, from one pass over them: every line's stamp, the
//! saturated blobs (the retroreflectors, found before anything is rasterized; a pause of the
//! recorder closes every open blob), the flight rows ([`super::rows`]), the row of each line,
//! and the UTM zone of the outputs (the one asked for, else the mission's, else that of the
//! mean IMU position over the rows).
//! Must not: hold a raw line beyond the blob tracker's window, or georeference a sample (the
//! layout is what georeferencing and the strips start from).

use std::path::Path;

use super::blobs::{Blob, BlobTracker};
use super::pose::PoseSource;
use super::rows::{find_rows, RowSpan};
use super::scanner::ScannerGeometry;
use super::GeorefError;
use crate::geo::Utm;
use crate::tape::{Body, ReadOptions, Stream, Tape, TopicNames};

/// A line stamp this much after the one before it is a pause of the recorder, s.
const PAUSE_S: f64 = 0.5;

/// Lines between the positions averaged for the UTM zone.
const ZONE_EVERY_LINES: usize = 50;

/// What pass one needs to know besides the tape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayoutOptions {
    /// Rows shorter than this many lines are turn fragments, dropped.
    pub min_row_lines: usize,
    /// The EPSG code of the outputs (before the mission's).
    pub epsg: Option<u32>,
}

/// The lines of a tape, stamps and rows: pass one's result.
#[derive(Debug, Clone)]
pub struct TapeLayout {
    /// Stamp of every scan line (tape line index), UTC s.
    pub stamps_s: Vec<f64>,
    /// The blobs whole inside the swath and the recording.
    pub blobs: Vec<Blob>,
    /// The flight rows, in line order; never empty.
    pub rows: Vec<RowSpan>,
    /// The projection of the outputs.
    pub utm: Utm,
    /// Per line, the index into `rows` of its row (`None` outside every row).
    row_of_line: Vec<Option<usize>>,
}

/// Opens a tape for its scan lines (the one stream georeferencing reads) under the topic
/// names `topics`.
pub fn open_lines(path: &Path, topics: &TopicNames) -> Result<Tape, GeorefError> {
    let opts = ReadOptions { topics: topics.clone(), required: vec![Stream::ScannerLine], ..ReadOptions::default() };
    Ok(Tape::open(path, &opts)?)
}

impl TapeLayout {
    /// Pass one over the lines of `tape` (read from `tape_path`) with its `scanner`, the rows
    /// cut on `poses`.
    pub fn read(
        tape_path: &Path,
        tape: &Tape,
        scanner: &ScannerGeometry,
        poses: &dyn PoseSource,
        opts: &LayoutOptions,
    ) -> Result<Self, GeorefError> {
        let mission_epsg = tape.mission_config().ok().and_then(|m| m.utm_epsg);
        let n = scanner.pixels;
        let mut stamps_s: Vec<f64> = Vec::new();
        let mut tracker = BlobTracker::new(scanner.saturation_dn);
        let mut blobs = Vec::new();
        let mut messages = tape.messages()?;
        for m in messages.by_ref() {
            if let Body::ScannerLine(line) = m.body {
                let t = m.stamp.as_secs_f64();
                if stamps_s.last().is_some_and(|&p| t - p > PAUSE_S) {
                    blobs.extend(tracker.finish(n));
                }
                if line.pixels.len() == n {
                    tracker.push(stamps_s.len(), &line.pixels);
                }
                stamps_s.push(t);
            }
        }
        blobs.extend(tracker.finish(n));
        if stamps_s.is_empty() {
            let topic = tape.resolution.found.get(&Stream::ScannerLine).map(|f| f.topic.clone());
            let lost: Vec<_> =
                messages.problems().iter().filter(|p| p.index().is_some() && p.topic() == topic.as_deref()).collect();
            if let Some(first) = lost.first() {
                let (path, skipped) = (tape_path.to_path_buf(), lost.len() as u64);
                return Err(GeorefError::NoLines { path, skipped, first: first.to_string() });
            }
        }
        let rows = find_rows(&stamps_s, poses, opts.min_row_lines);
        if rows.is_empty() {
            return Err(GeorefError::NoRows { path: tape_path.to_path_buf(), lines: stamps_s.len() });
        }
        let zone = |what: &'static str| move |source| GeorefError::Zone { path: tape_path.to_path_buf(), what, source };
        let utm = match (opts.epsg, mission_epsg) {
            (Some(e), _) => Utm::from_epsg(e).map_err(zone("the EPSG code asked for (`--epsg`)"))?,
            (None, Some(e)) => Utm::from_epsg(e).map_err(zone(
                "metadata record `dovetail.mission`, key `utm_epsg`; correct the record or give `--epsg`",
            ))?,
            (None, None) => {
                let (lat_deg, lon_deg) = mean_position_deg(&stamps_s, &rows, poses)?;
                Utm::of_point(lat_deg, lon_deg)
                    .map_err(zone("the mean position of the rows; give the grid with `--epsg`"))?
            }
        };
        let mut row_of_line = vec![None; stamps_s.len()];
        for (k, r) in rows.iter().enumerate() {
            row_of_line[r.first_line..r.end_line].fill(Some(k));
        }
        Ok(TapeLayout { stamps_s, blobs, rows, utm, row_of_line })
    }

    /// The index into [`Self::rows`] of line `line`'s row; `None` outside every row (or the
    /// tape).
    pub fn row_of(&self, line: usize) -> Option<usize> {
        self.row_of_line.get(line).copied().flatten()
    }

    /// Lines in no row.
    pub fn lines_outside_rows(&self) -> usize {
        self.stamps_s.len() - self.rows.iter().map(|r| r.lines()).sum::<usize>()
    }
}

/// The mean IMU latitude and longitude over the rows, every [`ZONE_EVERY_LINES`] lines, deg.
fn mean_position_deg(stamps_s: &[f64], rows: &[RowSpan], poses: &dyn PoseSource) -> Result<(f64, f64), GeorefError> {
    let (mut lat, mut lon, mut k) = (0.0, 0.0, 0.0);
    for r in rows {
        for i in (r.first_line..r.end_line).step_by(ZONE_EVERY_LINES) {
            let p = poses.pose_at(stamps_s[i])?;
            lat += p.position.lat_deg;
            lon += p.position.lon_deg;
            k += 1.0;
        }
    }
    Ok((lat / k, lon / k))
}

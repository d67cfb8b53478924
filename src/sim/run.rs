//! Running a scenario, in named steps: fly the truth ([`motion`]: the path laid out, gusts),
//! its clock (`Epochs`) and the scan lines along the rows (`LinePlan`); make the sensors
//! (`Flight::new`: the INS of `ins_source`, the GNSS receiver, the scanner and its scene); stream
//! the flight onto the tape in blocks of simulated time (`Flight::fly`: the block's GNSS
//! fixes, INS epochs with their truth rows, and scan lines rendered in parallel, each from its
//! own noise stream, merged in stamp order); finally write the other outputs
//! (`write_outputs`: truth table, survey, plan flown, flight summary).
//!
//! Output folder: `tape.mcap`, `truth.parquet`, `truth.csv`, `retro.csv`, `plan.toml`,
//! `flight.json`; every file via a temporary name and a rename, all byte-reproducible from
//! the seed. Must not: print (the CLI reports), or keep more than one block of messages.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::gnss::Receiver;
use super::ins_source::InsSource;
use super::motion::{Gusts, Motion, TruthState};
use super::path::{FlightPath, PathDesign, SegmentKind};
use super::scanner::Scanner;
use super::scenario::{CompressionKey, Scenario};
use super::scene::Scene;
use super::{domain, SimError};
use crate::export::atomic::write_atomic;
use crate::export::trajectory::{self, CsvNumbers, ParquetStatistics, Row};
use crate::geo::frames::euler_deg_of_enu_from_flu;
use crate::geo::{Geodetic, LocalFrame};
use crate::tape::{
    Body, Compression, GnssConfig, Header, Imu, MissionConfig, NavSatFix, NavSatStatus, Quaternion, ScanLine,
    TapeMetadata, TapeWriter, Twist, TwistStamped, Vector3 as MsgVector3, WriterOptions,
};
use crate::time::UtcNs;

/// The files a simulation writes, in this order.
pub const OUTPUT_FILES: [&str; 6] =
    ["tape.mcap", "truth.parquet", "truth.csv", "retro.csv", "plan.toml", "flight.json"];

/// Length of one block of simulated time, ns.
const BLOCK_NS: i64 = 2_000_000_000;

/// What a simulation produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SimReport {
    pub files: Vec<PathBuf>,
    pub duration_s: f64,
    pub ins_epochs: u64,
    pub gnss_fixes: u64,
    pub gnss_no_fix: u64,
    pub gnss_outliers: u64,
    pub scan_lines: u64,
    pub rows_flown: usize,
    pub elapsed_s: f64,
}

/// A scan line to render: global index, stamp offset (ns from the start), row.
#[derive(Debug, Clone, Copy)]
struct LineJob {
    index: u64,
    offset_ns: i64,
}

fn msg_vec(v: &Vector3<f64>) -> MsgVector3 {
    MsgVector3 { x: v.x, y: v.y, z: v.z }
}

/// The path of a scenario.
pub fn flight_path(s: &Scenario) -> Result<FlightPath, SimError> {
    let rows: Vec<_> = s.plan.rows[s.rows.clone()].iter().collect();
    let design = PathDesign {
        speed_mps: s.plan.ground_speed_mps,
        turn_time_s: s.plan.turn_time_s,
        transit_in_s: s.transit_in_s,
        transit_out_s: s.transit_out_s,
        max_bank_deg: s.flight.max_bank_deg,
        roll_in_s: s.flight.roll_in_s,
    };
    FlightPath::new(&rows, &design)
}

/// The truth model of a scenario and seed.
pub fn motion(s: &Scenario, seed: u64) -> Result<Motion, SimError> {
    let path = flight_path(s)?;
    let gusts = Gusts::new(&s.wind, seed);
    Ok(Motion::new(
        path,
        gusts,
        s.plan.local_frame(),
        s.plan.altitude_m,
        &s.wind,
        s.flight.angle_of_attack_deg,
        &s.flight.manoeuvres,
    ))
}

/// The flown duration, s.
pub fn duration_s(s: &Scenario, m: &Motion) -> f64 {
    s.flight.duration_s.map_or(m.path.duration_s, |d| d.min(m.path.duration_s))
}

fn compression(c: CompressionKey) -> Compression {
    match c {
        CompressionKey::None => Compression::None,
        CompressionKey::Zstd => Compression::Zstd,
        CompressionKey::Lz4 => Compression::Lz4,
    }
}

/// The clock of a simulation: the flown duration and the INS output epochs.
#[derive(Debug, Clone, Copy)]
struct Epochs {
    duration_s: f64,
    /// INS output interval and the last stamp, ns from the start.
    dt_ns: i64,
    end_ns: i64,
    count: u64,
}

impl Epochs {
    fn new(s: &Scenario, motion: &Motion) -> Epochs {
        let duration_s = duration_s(s, motion);
        let dt_ns = (1e9 / s.ins.rate_hz).round() as i64;
        let end_ns = (duration_s * 1e9).round() as i64;
        Epochs { duration_s, dt_ns, end_ns, count: (end_ns / dt_ns) as u64 + 1 }
    }
}

/// The scan lines to render — along the rows only, at the line rate from each row's start —
/// and each path segment's entry of flight.json (with its first line and line count).
struct LinePlan {
    lines: Vec<LineJob>,
    segments_json: Vec<serde_json::Value>,
}

impl LinePlan {
    fn new(s: &Scenario, motion: &Motion, duration_s: f64) -> LinePlan {
        let mut lines = Vec::new();
        let mut segments_json = Vec::new();
        for seg in &motion.path.segments {
            let first_line = lines.len();
            if let SegmentKind::Row(_) = seg.kind {
                let (t0_ns, t1_ns) = ((seg.t0_s * 1e9).round() as i64, (seg.t1_s.min(duration_s) * 1e9).round() as i64);
                let mut j = 0i64;
                loop {
                    let offset_ns = t0_ns + ((j as f64) * 1e9 / s.scanner.line_rate_hz).round() as i64;
                    if offset_ns > t1_ns {
                        break;
                    }
                    lines.push(LineJob { index: lines.len() as u64, offset_ns });
                    j += 1;
                }
            }
            segments_json.push(serde_json::json!({
                "segment": seg.kind, "t0_s": seg.t0_s, "t1_s": seg.t1_s,
                "first_line": first_line, "lines": lines.len() - first_line,
            }));
        }
        LinePlan { lines, segments_json }
    }
}

/// What the GNSS receiver recorded.
#[derive(Debug, Default)]
struct GnssCounts {
    fixes: u64,
    no_fix: u64,
    outliers: u64,
    outliers_s: Vec<f64>,
}

/// A message of a block: its stamp (ns from the start), its order among messages of the same
/// stamp (IMU, INS fix, INS velocity, GNSS fix, scan line, raw IMU) and the message.
type Message = (i64, u8, Body);

/// The flight in progress: the sensors, how far each stream has got, and what it recorded —
/// the truth table and the GNSS counts. Streamed in blocks of [`BLOCK_NS`].
struct Flight<'a> {
    s: &'a Scenario,
    seed: u64,
    motion: &'a Motion,
    epochs: Epochs,
    ins: InsSource<'a>,
    receiver: Receiver,
    /// The receiver's σ horizontal and vertical, m.
    sigma_m: (f64, f64),
    frame: LocalFrame,
    scanner: Scanner,
    scene: Scene,
    lines: &'a [LineJob],
    next_epoch: u64,
    next_fix_ns: i64,
    next_line: usize,
    /// The valid fixes of the current block (an epoch's `gnss_used`).
    valid_fixes_ns: Vec<i64>,
    truth: Vec<Row>,
    gnss: GnssCounts,
}

impl<'a> Flight<'a> {
    /// Makes the INS, the GNSS receiver, the scanner and its scene.
    fn new(
        s: &'a Scenario,
        motion: &'a Motion,
        seed: u64,
        epochs: Epochs,
        lines: &'a [LineJob],
    ) -> Result<Self, SimError> {
        let ins = InsSource::new(s, motion, seed, epochs.count)?;
        let receiver = Receiver::new(s, seed);
        let scanner = Scanner::new(s);
        let survey: Vec<Geodetic> =
            s.plan.survey.iter().map(|p| Geodetic::new(p.lat_deg, p.lon_deg, p.height_m)).collect();
        let scene = Scene::new(
            &s.plan.local_frame(),
            s.plan.terrain_height_m,
            &survey,
            s.scanner.retro_diameter_m,
            super::mix64(seed ^ domain::SCENE),
        );
        Ok(Flight {
            s,
            seed,
            motion,
            epochs,
            ins,
            sigma_m: receiver.sigma_m(),
            receiver,
            frame: s.plan.local_frame(),
            scanner,
            scene,
            lines,
            next_epoch: 0,
            next_fix_ns: 0,
            next_line: 0,
            valid_fixes_ns: Vec::new(),
            truth: Vec::new(),
            gnss: GnssCounts::default(),
        })
    }

    /// The tape's metadata: scanner, GNSS and mission configuration.
    fn metadata(&self) -> TapeMetadata {
        let s = self.s;
        TapeMetadata {
            scanner: Some(self.scanner.config.clone()),
            gnss: Some(GnssConfig {
                lever_arm_m: s.gnss.lever_arm_m,
                sigma_horizontal_m: self.sigma_m.0,
                sigma_vertical_m: self.sigma_m.1,
            }),
            mission: Some(MissionConfig {
                name: s.name.clone(),
                terrain_height_m: s.plan.terrain_height_m,
                utm_epsg: s.plan.utm_epsg,
            }),
            records: Default::default(),
        }
    }

    /// Flies the whole flight onto `tape`, block by block, each block's messages in stamp order.
    fn fly<W: std::io::Write + std::io::Seek>(&mut self, tape: &mut TapeWriter<W>) -> Result<(), SimError> {
        let mut block_start = 0i64;
        while block_start <= self.epochs.end_ns {
            let block_end = (block_start + BLOCK_NS).min(self.epochs.end_ns + 1);
            let mut messages: Vec<Message> = Vec::new();
            self.gnss_fixes(block_end, &mut messages);
            self.ins_epochs(block_end, &mut messages);
            self.scan_lines(block_end, &mut messages);
            messages.sort_by_key(|(t, order, _)| (*t, *order));
            for (_, _, body) in &messages {
                tape.write(body)?;
            }
            if block_start % 600_000_000_000 == 0 && block_start > 0 {
                tracing::info!("simulated {:.0} of {:.0} s", block_start as f64 * 1e-9, self.epochs.duration_s);
            }
            block_start = block_end;
        }
        Ok(())
    }

    /// The GNSS fixes stamped before `block_end` (the block's valid ones noted for the truth).
    fn gnss_fixes(&mut self, block_end: i64, messages: &mut Vec<Message>) {
        let (sigma_h, sigma_v) = self.sigma_m;
        let gnss_dt_ns = (1e9 / self.s.gnss.rate_hz).round() as i64;
        self.valid_fixes_ns.clear();
        while self.next_fix_ns < block_end && !self.receiver.silent() {
            let t_ns = self.next_fix_ns;
            let st = self.motion.state(t_ns as f64 * 1e-9);
            if let Some(fix) = self.receiver.fix(&st, &self.frame) {
                let header = Header::at(UtcNs(self.s.start.0 + t_ns), "gnss_antenna");
                let valid = fix.status >= 0;
                if valid {
                    self.valid_fixes_ns.push(t_ns);
                    self.gnss.fixes += 1;
                } else {
                    self.gnss.no_fix += 1;
                }
                if fix.outlier {
                    self.gnss.outliers += 1;
                    self.gnss.outliers_s.push(t_ns as f64 * 1e-9);
                }
                let (cov, ty) = if valid {
                    ([sigma_h * sigma_h, 0.0, 0.0, 0.0, sigma_h * sigma_h, 0.0, 0.0, 0.0, sigma_v * sigma_v], 2)
                } else {
                    ([0.0; 9], 0)
                };
                let msg = NavSatFix {
                    header,
                    status: NavSatStatus { status: fix.status, service: NavSatStatus::SERVICE_GPS },
                    latitude: fix.position.lat_deg,
                    longitude: fix.position.lon_deg,
                    altitude: fix.position.height_m,
                    position_covariance: cov,
                    position_covariance_type: ty,
                };
                messages.push((t_ns, 3, Body::GnssFix(msg)));
            }
            self.next_fix_ns += gnss_dt_ns;
        }
    }

    /// The INS epochs stamped before `block_end`: IMU, INS fix and velocity, and a truth row each.
    fn ins_epochs(&mut self, block_end: i64, messages: &mut Vec<Message>) {
        let dt_ns = self.epochs.dt_ns;
        while self.next_epoch < self.epochs.count && (self.next_epoch as i64) * dt_ns < block_end {
            let t_ns = self.next_epoch as i64 * dt_ns;
            let out = self.ins.epoch(self.next_epoch, t_ns, dt_ns);
            let stamp = UtcNs(self.s.start.0 + t_ns);
            let mut unknown = [0.0; 9];
            unknown[0] = -1.0;
            let q = out.enu_from_body;
            let imu = Imu {
                header: Header::at(stamp, "imu"),
                orientation: Quaternion { x: q.i, y: q.j, z: q.k, w: q.w },
                orientation_covariance: unknown,
                angular_velocity: msg_vec(&out.rate_body_radps),
                angular_velocity_covariance: unknown,
                linear_acceleration: msg_vec(&out.force_body_mps2),
                linear_acceleration_covariance: unknown,
            };
            let fix = NavSatFix {
                header: Header::at(stamp, "imu"),
                status: NavSatStatus { status: NavSatStatus::STATUS_FIX, service: NavSatStatus::SERVICE_GPS },
                latitude: out.lat_deg,
                longitude: out.lon_deg,
                altitude: out.height_m,
                position_covariance: [0.0; 9],
                position_covariance_type: 0,
            };
            let vel = TwistStamped {
                header: Header::at(stamp, "enu"),
                twist: Twist { linear: msg_vec(&out.vel_enu_mps), angular: MsgVector3::default() },
            };
            if self.s.ins.raw_topic {
                raw_imu_samples(&out.samples, self.s.start, messages);
            }
            messages.push((t_ns, 0, Body::Imu(imu)));
            messages.push((t_ns, 1, Body::InsFix(fix)));
            messages.push((t_ns, 2, Body::InsVelocity(vel)));
            let prev_ns = t_ns - dt_ns;
            let gnss_used = self.valid_fixes_ns.iter().any(|&f| f > prev_ns && f <= t_ns);
            self.truth.push(truth_row(&out.truth, stamp, gnss_used));
            self.next_epoch += 1;
        }
    }

    /// The scan lines stamped before `block_end`, rendered in parallel. Each line is exposed at
    /// its offset and stamped `stamp_delay_s` later (blocks by stamp, so the tape stays in time
    /// order).
    fn scan_lines(&mut self, block_end: i64, messages: &mut Vec<Message>) {
        let delay_ns = (self.s.scanner.stamp_delay_s * 1e9).round() as i64;
        let first = self.next_line;
        while self.next_line < self.lines.len() && self.lines[self.next_line].offset_ns + delay_ns < block_end {
            self.next_line += 1;
        }
        let (motion, scanner, scene, seed, start) = (self.motion, &self.scanner, &self.scene, self.seed, self.s.start);
        let rendered: Vec<(i64, Body)> = self.lines[first..self.next_line]
            .par_iter()
            .map(|job| {
                let st = motion.state(job.offset_ns as f64 * 1e-9);
                let pixels = scanner.render(scene, &st.position_tan_m, &st.tan_from_body(), seed, job.index);
                let header = Header::at(UtcNs(start.0 + job.offset_ns + delay_ns), "scanner");
                (job.offset_ns + delay_ns, Body::ScannerLine(ScanLine { header, pixels }))
            })
            .collect();
        messages.extend(rendered.into_iter().map(|(t, b)| (t, 4, b)));
    }
}

/// The raw IMU topic's messages of one epoch's IMU intervals: each interval's measured means
/// stamped at its centre (`/ins/imu_raw`, docs/tape-format.md), orientation unused.
fn raw_imu_samples(samples: &[super::imu::ImuSample], start: UtcNs, messages: &mut Vec<Message>) {
    let mut unknown = [0.0; 9];
    unknown[0] = -1.0;
    for s in samples {
        let t_ns = (s.t0_s * 1e9).round() as i64 + (s.dt_s * 1e9).round() as i64 / 2;
        let imu = Imu {
            header: Header::at(UtcNs(start.0 + t_ns), "imu"),
            orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
            orientation_covariance: unknown,
            angular_velocity: msg_vec(&s.rate_body_radps),
            angular_velocity_covariance: unknown,
            linear_acceleration: msg_vec(&s.force_body_mps2),
            linear_acceleration_covariance: unknown,
        };
        messages.push((t_ns, 5, Body::ImuRaw(imu)));
    }
}

/// The truth table's row of a true state at `stamp` (sigmas 0).
fn truth_row(truth: &TruthState, stamp: UtcNs, gnss_used: bool) -> Row {
    let (roll_deg, pitch_deg, heading_deg) = euler_deg_of_enu_from_flu(&truth.enu_from_body);
    let (g, v) = (truth.geodetic, truth.velocity_enu_mps);
    Row {
        time_s: stamp.as_secs_f64(),
        lat_deg: g.lat_deg,
        lon_deg: g.lon_deg,
        height_m: g.height_m,
        vel_enu_mps: [v.x, v.y, v.z],
        roll_deg,
        pitch_deg,
        heading_deg,
        gnss_used,
        ..Row::default()
    }
}

/// Writes every output after the tape — truth table, survey, plan flown, flight summary — into
/// `out_dir`; returns their paths in [`OUTPUT_FILES`] order.
fn write_outputs(flight: &Flight, plan: &LinePlan, out_dir: &Path) -> Result<Vec<PathBuf>, SimError> {
    let (s, seed) = (flight.s, flight.seed);
    let dir = |name: &str| out_dir.join(name);
    trajectory::write_parquet(&dir(OUTPUT_FILES[1]), &flight.truth, ParquetStatistics::Full)?;
    trajectory::write_csv(&dir(OUTPUT_FILES[2]), &flight.truth, CsvNumbers::Shortest)?;
    let (sigma_h, sigma_v) = flight.sigma_m;
    let turn = flight.motion.path.turn_figures();
    let summary = serde_json::json!({
        "scenario": s.name, "seed": seed, "start_time_s": s.start.as_secs_f64(), "duration_s": flight.epochs.duration_s,
        "ins_rate_hz": s.ins.rate_hz, "ins_errors": s.ins.errors, "line_rate_hz": s.scanner.line_rate_hz, "ifov_rad": s.ifov_rad,
        "rows": s.rows.clone().collect::<Vec<_>>(), "segments": plan.segments_json,
        "turn_rate_deg_s": turn.map(|t| t.0.to_degrees()), "turn_away_s": turn.map(|t| t.1),
        "gnss": { "mode": s.gnss.mode, "sigma_horizontal_m": sigma_h, "sigma_vertical_m": sigma_v,
                  "correlation_time_s": s.gnss_tau_s, "white_fraction": s.gnss_white_fraction, "fixes": flight.gnss.fixes, "no_fix": flight.gnss.no_fix,
                  "outliers_at_s": flight.gnss.outliers_s },
        "ins_epochs": flight.epochs.count, "scan_lines": plan.lines.len(),
    });
    let mut summary = summary;
    if s.ins.raw_topic {
        summary["imu_raw_topic"] = serde_json::json!({ "topic": "/ins/imu_raw", "rate_hz": s.ins.imu_rate_hz });
    }
    if let Some(imu) = flight.ins.imu_errors_json() {
        summary["imu_errors"] = imu;
    }
    let text_files = [
        (OUTPUT_FILES[3], crate::plan::output::survey_csv(&s.plan)),
        (OUTPUT_FILES[4], toml::to_string(&s.plan_file).unwrap_or_default()),
        (OUTPUT_FILES[5], serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n"),
    ];
    for (name, text) in text_files {
        write_atomic(&dir(name), text.as_bytes()).map_err(|e| write_err(&dir(name), e))?;
    }
    Ok(OUTPUT_FILES[1..].iter().map(|name| dir(name)).collect())
}

fn write_err(path: &Path, e: std::io::Error) -> SimError {
    SimError::Write { path: path.to_path_buf(), detail: e.to_string() }
}

/// Simulates scenario `s` with `seed` into `out_dir` (created if missing): flies the truth,
/// makes the INS, GNSS and scanner records of it onto the tape, then writes the other outputs.
pub fn simulate(s: &Scenario, seed: u64, out_dir: &Path) -> Result<SimReport, SimError> {
    let clock = Instant::now();
    std::fs::create_dir_all(out_dir).map_err(|e| write_err(out_dir, e))?;
    let motion = motion(s, seed)?;
    let epochs = Epochs::new(s, &motion);
    let plan = LinePlan::new(s, &motion, epochs.duration_s);
    let mut flight = Flight::new(s, &motion, seed, epochs, &plan.lines)?;
    let options = WriterOptions {
        compression: compression(s.tape.compression),
        chunk_size: s.tape.chunk_size_bytes,
        ..WriterOptions::default()
    };
    let mut options = options;
    if s.ins.raw_topic {
        options.streams.push(crate::tape::Stream::ImuRaw);
    }
    let tape_path = out_dir.join(OUTPUT_FILES[0]);
    let mut tape = TapeWriter::create(&tape_path, &options, &flight.metadata())?;
    flight.fly(&mut tape)?;
    tape.finish()?;
    let mut files = vec![tape_path];
    files.extend(write_outputs(&flight, &plan, out_dir)?);
    Ok(SimReport {
        files,
        duration_s: epochs.duration_s,
        ins_epochs: epochs.count,
        gnss_fixes: flight.gnss.fixes,
        gnss_no_fix: flight.gnss.no_fix,
        gnss_outliers: flight.gnss.outliers,
        scan_lines: plan.lines.len() as u64,
        rows_flown: s.rows.len(),
        elapsed_s: clock.elapsed().as_secs_f64(),
    })
}

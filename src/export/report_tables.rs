//! The detail tables of report.html: every section of report.json that the summary table
//! condenses — counts, GNSS gaps, gating rejections, model mismatches, the self-tuning, the
//! configuration, consistency and innovations, truth, the retroreflector aiding, inputs with
//! their hashes — and the georeferencing's rows, alignment, calibration and coverage.
//! Must not: judge (`export::qc` does) or compute results.

use std::fmt::Write;

use super::html::{esc, pairs, table, Cell};
use crate::smooth::report::ProcessReport;
use crate::strips::GeorefSummary;

pub(super) fn h3(out: &mut String, title: &str) {
    let _ = writeln!(out, "<h3>{}</h3>", esc(title));
}

fn opt(v: Option<f64>) -> Cell {
    v.map_or(Cell::text("–"), Cell::num)
}

fn triple(v: &[f64]) -> String {
    v.iter().map(|x| crate::export::qc::number(*x)).collect::<Vec<_>>().join(" / ")
}

/// The trajectory's tables; times from the first epoch of the track.
pub fn trajectory(r: &ProcessReport) -> String {
    let t0 = r.track.first().map_or(0.0, |p| p.time_s);
    let mut out = String::new();
    counts_sigma_gaps(&mut out, r, t0);
    mismatches_tuning(&mut out, r, t0);
    super::report_raw::raw_imu(&mut out, r);
    super::report_raw::lever_arm(&mut out, r);
    consistency_truth_retro(&mut out, r, t0);
    config_inputs(&mut out, r);
    out
}

/// Counts, the smoothed 1σ and the GNSS gaps.
fn counts_sigma_gaps(out: &mut String, r: &ProcessReport, t0: f64) {
    h3(out, "Counts");
    let n = &r.counts;
    let mut rows = vec![
        ("INS epochs", Cell::int(n.epochs)),
        ("GNSS fixes", Cell::int(n.fixes)),
        ("fixes outside the INS span", Cell::int(n.fixes_outside_ins_span)),
        ("fixes applied", Cell::int(n.fixes_applied)),
        ("fixes rejected", Cell::int(n.fixes_rejected)),
        ("retroreflector fixes applied", Cell::int(n.retro_fixes_applied)),
        ("smoother nodes", Cell::int(n.nodes)),
        ("checkpoints", Cell::int(n.checkpoints)),
    ];
    let messages: Vec<String> = n.messages.iter().map(|(k, v)| format!("{k} {v}")).collect();
    rows.push(("messages read per stream", Cell::text(messages.join(", "))));
    out.push_str(&pairs(rows));

    h3(out, "Smoothed 1σ");
    let s = &r.smoothed_sigma;
    let deg = |v: [f64; 3]| triple(&v.map(f64::to_degrees));
    out.push_str(&table(
        None,
        &["", "RMS", "max"],
        vec![
            vec![Cell::text("horizontal, m"), Cell::num(s.horizontal_rms_m), Cell::num(s.horizontal_max_m)],
            vec![Cell::text("up, m"), Cell::num(s.up_rms_m), Cell::num(s.up_max_m)],
            vec![
                Cell::text("roll / pitch / heading, deg"),
                Cell::Num(deg(s.attitude_rms_rph_rad)),
                Cell::Num(deg(s.attitude_max_rph_rad)),
            ],
        ],
    ));

    h3(out, &format!("GNSS gaps ({})", r.gaps.len()));
    if r.gaps.is_empty() {
        out.push_str("<p>None longer than the gap threshold.</p>\n");
    } else {
        let rows = r
            .gaps
            .iter()
            .map(|g| {
                vec![
                    Cell::num(g.start_from_first_epoch_s),
                    Cell::num(g.duration_s),
                    Cell::text(crate::time::UtcNs::from_secs_f64(g.start_s).to_rfc3339()),
                ]
            })
            .collect();
        out.push_str(&table(None, &["start from the first epoch, s", "duration, s", "start, UTC"], rows));
    }

    h3(
        out,
        &format!(
            "Fixes rejected by the χ² gate ({}; gate NIS {})",
            r.gating.rejected.len(),
            crate::export::qc::number(r.gating.gate_nis)
        ),
    );
    if !r.gating.rejected.is_empty() {
        let rows = r
            .gating
            .rejected
            .iter()
            .map(|x| {
                vec![
                    Cell::num(x.time_s - t0),
                    Cell::num(x.nis),
                    Cell::Num(triple(&x.innovation_north_east_up_m)),
                    Cell::int(x.tape_index),
                ]
            })
            .collect();
        out.push_str(&table(
            None,
            &["time from the first epoch, s", "NIS", "innovation N / E / U, m", "tape message index"],
            rows,
        ));
    }
}

/// The model mismatches and the self-tuning.
fn mismatches_tuning(out: &mut String, r: &ProcessReport, t0: f64) {
    h3(out, &format!("Model mismatches ({})", r.model_mismatch.len()));
    if !r.model_mismatch.is_empty() {
        let rows = r
            .model_mismatch
            .iter()
            .map(|m| {
                vec![
                    Cell::num(m.start_s - t0),
                    Cell::num(m.end_s - t0),
                    Cell::int(m.fixes),
                    Cell::Num(triple(&m.innovation_m)),
                    Cell::Num(triple(&m.added_sigma_position_m)),
                    Cell::Num(triple(&m.added_sigma_velocity_mps)),
                ]
            })
            .collect();
        out.push_str(&table(
            None,
            &[
                "start, s",
                "end, s",
                "fixes",
                "largest innovation N / E / U, m",
                "σ added, position m",
                "σ added, velocity m/s",
            ],
            rows,
        ));
    }

    if let Some(t) = &r.self_tuning {
        h3(out, "Self-tuning");
        let rows = t
            .parameters
            .iter()
            .map(|p| {
                vec![
                    Cell::text(p.name),
                    Cell::num(p.initial),
                    Cell::num(p.value),
                    opt(p.sigma_factor),
                    Cell::text(if p.fixed { "fixed" } else { "tuned" }),
                ]
            })
            .collect();
        out.push_str(&table(None, &["parameter", "initial", "value", "σ factor (×/÷)", ""], rows));
        let _ = writeln!(
            out,
            "<p>{} passes over {} fixes (window {} s); objective {} → {}. {}</p>",
            t.passes,
            t.fixes_used,
            crate::export::qc::number(t.window_s),
            crate::export::qc::number(t.objective_initial),
            crate::export::qc::number(t.objective_final),
            esc(t.note)
        );
    }
}

/// Consistency and innovations, the truth comparison and the retroreflector aiding.
fn consistency_truth_retro(out: &mut String, r: &ProcessReport, t0: f64) {
    h3(out, "Consistency and innovations");
    let k = &r.consistency;
    let i = &r.innovations;
    out.push_str(&pairs(vec![
        ("smoother nodes checked", Cell::int(k.nodes_checked)),
        ("smoothed variance above the filtered, nodes", Cell::int(k.smoothed_variance_above_filtered_nodes)),
        ("worst smoothed / filtered variance", Cell::num(k.worst_smoothed_over_filtered_variance)),
        ("forward–smoother separation beyond 3σ, nodes", Cell::int(k.forward_smoother_separation_over_3sigma_nodes)),
        ("largest forward–smoother separation, σ", Cell::num(k.max_forward_smoother_separation_sigma)),
        ("accepted GNSS innovations", Cell::int(i.accepted)),
        ("mean NIS per degree of freedom", Cell::num(i.mean_nis_per_dof)),
        ("NIS 95 % band (χ², 3 dof)", Cell::Num(triple(&i.nis_band_95))),
        ("fraction of NIS inside the band", Cell::num(i.fraction_nis_in_band)),
        ("normalized innovation RMS N / E / U", Cell::Num(triple(&i.normalized_rms_north_east_up))),
    ]));
    let _ = writeln!(out, "<p class=\"sub\">{}</p>", esc(k.note));

    if let Some(t) = &r.truth {
        h3(out, "Against truth");
        let c = &t.comparison;
        let rows = t
            .components
            .iter()
            .enumerate()
            .map(|(j, name)| vec![Cell::text(name), Cell::num(c.rms[j]), Cell::num(c.max_abs[j])])
            .collect();
        out.push_str(&table(None, &["error", "RMS", "max |e|"], rows));
        let mut rows = vec![
            ("horizontal RMS, m", Cell::num(c.horizontal_rms_m)),
            ("epochs matched / unmatched", Cell::text(format!("{} / {}", c.matched, c.unmatched))),
        ];
        if let (Some(rms), Some(max)) = (c.velocity_rms_mps, c.velocity_max_abs_mps) {
            rows.push(("velocity RMS E / N / U, m/s", Cell::Num(triple(&rms))));
            rows.push(("velocity max |e| E / N / U, m/s", Cell::Num(triple(&max))));
        }
        for (what, n) in [
            ("NEES (dof, mean, 95 % band, fraction inside)", &t.nees),
            ("position NEES (dof, mean, 95 % band, fraction inside)", &t.position_nees),
            ("attitude NEES (dof, mean, 95 % band, fraction inside)", &t.attitude_nees),
        ] {
            rows.push((
                what,
                Cell::text(format!(
                    "{}, {}, {}, {}",
                    n.dof,
                    crate::export::qc::number(n.mean),
                    triple(&n.band_95),
                    crate::export::qc::number(n.fraction_in_band)
                )),
            ));
        }
        out.push_str(&pairs(rows));
    }

    if let Some(a) = &r.retro_aiding {
        h3(out, "Retroreflector aiding");
        out.push_str(&pairs(vec![
            ("sightings", Cell::int(a.sightings)),
            ("applied / rejected / unusable", Cell::text(format!("{} / {} / {}", a.applied, a.rejected, a.unusable))),
            ("gate NIS", Cell::num(a.gate_nis)),
            ("mean NIS", opt(a.nis_mean)),
            (
                "passes (association gate m: sightings)",
                Cell::text(
                    a.passes
                        .iter()
                        .map(|p| {
                            format!(
                                "{}: {} m: {}",
                                p.pass,
                                crate::export::qc::number(p.association_gate_m),
                                p.sightings
                            )
                        })
                        .collect::<Vec<_>>()
                        .join("; "),
                ),
            ),
        ]));
        let rows = a
            .fixes
            .iter()
            .map(|f| {
                vec![
                    Cell::int(f.id),
                    Cell::num(f.time_s - t0),
                    Cell::Num(triple(&f.innovation_north_east_m)),
                    Cell::Num(triple(&f.sigma_north_east_m)),
                    Cell::num(f.nis),
                    Cell::text(if f.accepted { "applied" } else { "rejected" }),
                ]
            })
            .collect();
        out.push_str(&table(None, &["target", "time, s", "innovation N / E, m", "σ N / E, m", "NIS", ""], rows));
    }
}

/// The configuration of the final pass and the inputs.
fn config_inputs(out: &mut String, r: &ProcessReport) {
    h3(out, "Configuration of the final pass");
    let c = &r.config;
    out.push_str(&pairs(vec![
        ("states", Cell::int(c.states)),
        (
            "gate probability / NIS",
            Cell::text(format!("{} / {}", c.gate_probability, crate::export::qc::number(c.gate_nis))),
        ),
        ("GNSS correlation time, s", Cell::num(c.gnss_correlation_time_s)),
        ("GNSS white fraction", Cell::num(c.gnss_white_fraction)),
        ("GNSS variance scale", Cell::num(c.gnss_variance_scale)),
        ("gyro / accelerometer noise scale", Cell::text(format!("{} / {}", c.gyro_noise_scale, c.accel_noise_scale))),
        (
            "baro loop (rad/s, damping)",
            Cell::text(
                c.baro_loop_radps_damping.map_or("read from the tape".to_string(), |(w, z)| format!("{w}, {z}")),
            ),
        ),
        ("lever arm FLU, m", Cell::Num(triple(&c.lever_arm_flu_m))),
        ("GNSS σ horizontal / vertical, m", Cell::text(format!("{} / {}", c.sigma_horizontal_m, c.sigma_vertical_m))),
    ]));
    let s0 = &r.initial_sigma;
    let _ = writeln!(
        out,
        "<p>Initial 1σ: position N / E / U {} m, velocity N / E / U {} m/s, tilt E / N {} mrad, azimuth {} mrad ({}).</p>",
        triple(&[s0.north_m, s0.east_m, s0.up_m]),
        triple(&[s0.velocity_north_mps, s0.velocity_east_mps, s0.velocity_up_mps]),
        triple(&[1e3 * s0.tilt_east_rad, 1e3 * s0.tilt_north_rad]),
        crate::export::qc::number(1e3 * s0.azimuth_rad),
        esc(s0.note)
    );
    if let Some(v) = &r.vertical_inputs {
        let _ = writeln!(
            out,
            "<p>Vertical-channel inputs: largest height correction {} m, vertical velocity {} m/s, trend {} m/s² — {}.</p>",
            crate::export::qc::number(v.max_abs_height_m),
            crate::export::qc::number(v.max_abs_vertical_velocity_mps),
            crate::export::qc::number(v.vertical_velocity_trend_mps2),
            esc(v.note)
        );
    }

    h3(out, "Inputs");
    let mut rows = vec![vec![
        Cell::text("tape"),
        Cell::text(&r.inputs.tape.path),
        Cell::int(r.inputs.tape.bytes),
        Cell::Hash(r.inputs.tape.sha256.clone()),
    ]];
    let mut more = |name: &str, f: Option<&crate::smooth::report::InputFile>| {
        if let Some(f) = f {
            rows.push(vec![Cell::text(name), Cell::text(&f.path), Cell::int(f.bytes), Cell::Hash(f.sha256.clone())]);
        }
    };
    more("truth", r.inputs.truth.as_ref());
    more("survey", r.inputs.survey.as_ref().and_then(|s| s.as_ref()));
    more("DEM", r.inputs.dem.as_ref().and_then(|s| s.as_ref()));
    out.push_str(&table(None, &["input", "file", "bytes", "SHA-256"], rows));
    let _ = writeln!(
        out,
        "<p>Tape problems: {}{}.</p>",
        if r.tape_problems.is_empty() { "none".to_string() } else { esc(&r.tape_problems.join("; ")) },
        if r.tape_data_loss { " (messages lost)" } else { "" }
    );
}

/// `{:.1}` of a finite figure, else a dash.
fn f1(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}")
    } else {
        "–".to_string()
    }
}

/// The georeferencing's tables: rows, retroreflectors, alignment, calibration, coverage.
pub fn georef(g: &GeorefSummary) -> String {
    let mut out = String::new();
    strips_retro(&mut out, g);
    alignment_calibration(&mut out, g);
    coverage(&mut out, g);
    out
}

/// The strips and the retroreflector sightings.
fn strips_retro(out: &mut String, g: &GeorefSummary) {
    h3(out, "Strips");
    let rows = g
        .rows
        .iter()
        .map(|r| {
            let shift = match &r.overlap_correlation {
                Some(c) if c.median_dx_px.is_finite() && c.median_dy_px.is_finite() => {
                    format!("{:+.2} / {:+.2} ({} tiles)", c.median_dx_px, c.median_dy_px, c.windows)
                }
                _ => "–".to_string(),
            };
            vec![
                Cell::int(r.row.number),
                Cell::int(r.row.lines()),
                Cell::Num(f1(r.row.heading_deg)),
                Cell::int(r.defined_cells),
                Cell::int(r.hole_cells),
                Cell::int(r.missed_samples),
                Cell::text(shift),
            ]
        })
        .collect();
    out.push_str(&table(
        None,
        &[
            "row",
            "lines",
            "heading, deg",
            "cells with data",
            "holes",
            "samples off the ground",
            "overlap shift to the rows before (median, px)",
        ],
        rows,
    ));
    let _ = writeln!(
        out,
        "<p>EPSG:{}, {} m pixels, grid {} × {} cells; {} lines ({} outside rows).</p>",
        g.epsg,
        crate::export::qc::number(g.pixel_m),
        g.grid_cols,
        g.grid_rows,
        g.lines,
        g.lines_outside_rows
    );
    h3(out, &format!("Retroreflectors ({} sightings)", g.retro_count));
    out.push_str(&pairs(vec![
        ("horizontal residual RMS, m", opt(g.retro_rms_horizontal_m)),
        ("normalized range residual RMS", opt(g.retro_normalized_range_rms)),
    ]));
    if !g.sightings.is_empty() {
        let rows = g
            .sightings
            .iter()
            .map(|s| {
                vec![
                    Cell::int(s.id),
                    Cell::int(s.row),
                    Cell::Num(format!("{:.2}", s.line)),
                    Cell::Num(format!("{:.2}", s.sample)),
                    Cell::Num(triple(&[s.residual_e_m, s.residual_n_m])),
                    Cell::Num(triple(&[s.sigma_e_m, s.sigma_n_m])),
                    Cell::Num(format!("{:.2} / {:.2}", s.range_m, s.survey_range_m)),
                ]
            })
            .collect();
        out.push_str(&table(
            None,
            &["target", "row", "line", "sample", "residual E / N, m", "σ E / N, m", "range measured / surveyed, m"],
            rows,
        ));
    }
}

/// The alignment and the global calibration.
fn alignment_calibration(out: &mut String, g: &GeorefSummary) {
    if let Some(a) = &g.alignment {
        h3(out, "Alignment");
        out.push_str(&pairs(vec![
            ("anchors (rejected)", Cell::text(format!("{} ({})", a.anchors, a.rejected_anchors))),
            ("tie points", Cell::int(a.ties.len())),
            ("misregistration at the tie points before, px RMS", opt(a.tie_rms_before_px)),
            (
                "after, px RMS / max",
                Cell::text(format!("{} / {}", opt_text(a.tie_rms_after_px), opt_text(a.tie_max_after_px))),
            ),
            ("anchors from the survey after, m RMS", opt(a.anchor_rms_after_m)),
        ]));
        let rows = a
            .corrections
            .iter()
            .map(|c| {
                vec![
                    Cell::int(c.row),
                    Cell::Num(triple(&[c.east_m, c.north_m])),
                    Cell::num(1e3 * c.rotation_rad),
                    Cell::text(if c.rotation_estimated { "estimated" } else { "not estimated" }),
                ]
            })
            .collect();
        out.push_str(&table(None, &["row", "shift E / N, m", "rotation, mrad", "rotation"], rows));
        if !a.ties.is_empty() {
            let rows = a
                .ties
                .iter()
                .map(|t| {
                    vec![
                        Cell::int(t.id),
                        Cell::text(format!("{} – {}", t.rows.0, t.rows.1)),
                        Cell::num(t.before_m),
                        Cell::num(t.after_m),
                        Cell::text(if t.rejected { "rejected" } else { "used" }),
                    ]
                })
                .collect();
            out.push_str(&table(None, &["target", "rows", "before, m", "after, m", ""], rows));
        }
    }
    if let Some(c) = &g.calibration {
        h3(out, "Global calibration");
        let k = &c.calibration;
        let with_sigma = |v: f64, s: f64, f: f64| {
            format!("{} ± {}", crate::export::qc::number(f * v), crate::export::qc::number(f * s))
        };
        let mut rows = vec![
            ("boresight roll, mrad", Cell::Num(with_sigma(k.roll_rad, c.sigma[0], 1e3))),
            ("boresight pitch, mrad", Cell::Num(with_sigma(k.pitch_rad, c.sigma[1], 1e3))),
            ("boresight yaw, mrad", Cell::Num(with_sigma(k.yaw_rad, c.sigma[2], 1e3))),
            ("line stamp delay, ms", Cell::Num(with_sigma(k.stamp_delay_s, c.sigma[3], 1e3))),
            (
                "information criterion, global / per row",
                Cell::text(format!("{} / {}", f1(c.bic_global), f1(c.bic_rows))),
            ),
            (
                "tie points after, px RMS / max",
                Cell::text(format!("{} / {}", opt_text(c.tie_rms_after_px), opt_text(c.tie_max_after_px))),
            ),
            ("anchors after, m RMS", opt(c.anchor_rms_after_m)),
            (
                "taken",
                Cell::text(if c.chosen {
                    "yes: instead of the per-row corrections"
                } else {
                    "no (not significant, or the per-row corrections fit better)"
                }),
            ),
        ];
        if let Some(m) = &c.remeasured {
            rows.push((
                "measured again with it: sightings, anchors m RMS, ties px RMS, beyond the outlier limit",
                Cell::text(format!(
                    "{}, {}, {}, {}",
                    m.sightings,
                    opt_text(m.anchor_rms_m),
                    opt_text(m.tie_rms_px),
                    m.rejected
                )),
            ));
        }
        out.push_str(&pairs(rows));
    }
}

/// The coverage of adjacent rows.
fn coverage(out: &mut String, g: &GeorefSummary) {
    if !g.coverage.is_empty() {
        h3(out, "Coverage of adjacent rows");
        let rows = g
            .coverage
            .iter()
            .map(|c| {
                vec![
                    Cell::text(format!("{} – {}", c.rows.0, c.rows.1)),
                    Cell::Num(f1(c.length_m)),
                    Cell::Num(format!("{} / {} / {}", f1(c.min_width_m), f1(c.mean_width_m), f1(c.max_width_m))),
                    Cell::Num(f1(c.overlap_area_m2)),
                    Cell::Num(f1(c.gap_area_m2)),
                    opt(c.planned_overlap_m),
                ]
            })
            .collect();
        out.push_str(&table(
            None,
            &[
                "rows",
                "length, m",
                "overlap min / mean / max, m",
                "overlap area, m²",
                "gap area, m²",
                "planned overlap, m",
            ],
            rows,
        ));
        out.push_str("<p>Footprints, overlaps and gaps as polygons: coverage.geojson.</p>\n");
    }
}

fn opt_text(v: Option<f64>) -> String {
    v.map_or("–".to_string(), crate::export::qc::number)
}

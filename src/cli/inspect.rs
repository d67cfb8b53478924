//! `dovetail inspect TAPE [--json]`: reads a whole flight tape and tells what it holds —
//! channels, types, counts, rates, time span, gaps (INS gaps, GNSS dropouts and no-fix runs,
//! scanner gaps), metadata — and every problem found, with message index and stamp. Exit code
//! 0 when the tape is clean, 3 when it was read but something was lost or invalid, 1 when it
//! cannot be read.
//!
//! Must not: compute anything itself (that is `tape::inspect`), or require any stream.

use std::fmt::Write as _;
use std::path::PathBuf;

use serde_json::{json, Value};

use crate::exit;
use crate::tape::inspect::{inspect, Report, StreamReport};
use crate::tape::{fmt_stamp, ReadOptions, Stream, TapeProblem};
use crate::time::UtcNs;

/// Gaps and problems printed per list in the human summary (the JSON has all that were kept).
const SHOWN: usize = 10;

#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// The flight tape (MCAP).
    pub tape: PathBuf,
    /// Print the report as one JSON object instead of a human summary.
    #[arg(long)]
    pub json: bool,
    /// A topic of the tape under another name than the contract's: `STREAM=TOPIC`, repeatable
    /// (the keys of a pipeline's `[topics]`, as `dovetail process --topic`).
    #[arg(long = "topic", value_name = "STREAM=TOPIC", value_parser = super::parse_topic)]
    pub topics: Vec<(String, String)>,
}

pub fn run(a: &InspectArgs) -> anyhow::Result<i32> {
    let options = ReadOptions {
        topics: super::topic_names(&a.topics),
        required: vec![],
        extensions: Stream::EXTENSIONS.to_vec(),
        ..ReadOptions::default()
    };
    let report = inspect(&a.tape, &options)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&to_json(&report))?);
    } else {
        print!("{}", human(&report));
    }
    Ok(if report.has_problems() { exit::DATA_LOSS } else { exit::SUCCESS })
}

fn secs(t: Option<UtcNs>) -> Value {
    t.map_or(Value::Null, |t| json!(t.as_secs_f64()))
}

fn problem_json(p: &TapeProblem) -> Value {
    json!({
        "kind": p.kind(),
        "index": p.index(),
        "topic": p.topic(),
        "stamp_ns": p.stamp().map(|s| s.0),
        "offset": p.offset(),
        "message": p.to_string(),
    })
}

fn stream_json(s: &StreamReport) -> Value {
    let gaps: Vec<Value> = s
        .gaps
        .iter()
        .map(|g| json!({"before_index": g.before_index, "after_index": g.after_index, "from_s": g.from.as_secs_f64(), "to_s": g.to.as_secs_f64(), "duration_s": g.duration_s()}))
        .collect();
    let runs: Vec<Value> = s
        .no_fix_runs
        .iter()
        .map(|r| json!({"first_index": r.first_index, "from_s": r.from.as_secs_f64(), "to_s": r.to.as_secs_f64(), "count": r.count}))
        .collect();
    let status: serde_json::Map<String, Value> =
        s.status_counts.iter().map(|(k, v)| (k.to_string(), json!(v))).collect();
    json!({
        "stream": s.stream.name(),
        "topic": s.topic,
        "found_by_type": s.by_type,
        "count": s.count,
        "first_s": secs(s.first),
        "last_s": secs(s.last),
        "mean_rate_hz": s.mean_rate_hz(),
        "nominal_period_s": s.nominal_period_s,
        "gap_count": s.gap_count,
        "gap_total_s": s.gap_total_s,
        "gaps": gaps,
        "no_fix_run_count": s.no_fix_run_count,
        "no_fix_runs": runs,
        "status_counts": status,
    })
}

fn to_json(r: &Report) -> Value {
    let channels: Vec<Value> = r
        .channels
        .iter()
        .map(|c| json!({"id": c.id, "topic": c.topic, "schema": c.schema, "message_encoding": c.message_encoding, "offered_qos_profiles": c.has_qos, "messages": c.messages, "stream": c.stream.map(Stream::name)}))
        .collect();
    let (first, last) = r.span().map_or((None, None), |(a, b)| (Some(a), Some(b)));
    json!({
        "path": r.path.display().to_string(),
        "library": r.library,
        "has_summary": r.has_summary,
        "file_bytes": r.file_bytes,
        "messages": r.messages_seen,
        "span": {"first_s": secs(first), "last_s": secs(last), "duration_s": r.span().map(|(a, b)| b.seconds_since(a))},
        "channels": channels,
        "streams": r.streams.iter().map(stream_json).collect::<Vec<_>>(),
        "metadata": r.metadata.records,
        "notes": r.notes,
        "problem_counts": r.problem_counts,
        "problems": r.problems.iter().map(problem_json).collect::<Vec<_>>(),
    })
}

fn human(r: &Report) -> String {
    let mut o = String::new();
    let summary = if r.has_summary { "with summary" } else { "no summary section (scanned)" };
    let _ = writeln!(o, "{}: {} bytes, {summary}, written by {}", r.path.display(), r.file_bytes, r.library);
    match r.span() {
        Some((a, b)) => {
            let _ = writeln!(o, "span: {} .. {} ({:.3} s)", fmt_stamp(a), fmt_stamp(b), b.seconds_since(a));
        }
        None => o.push_str("span: no messages\n"),
    }
    let _ = writeln!(o, "\nchannels ({} message records):", r.messages_seen);
    for c in &r.channels {
        let role = c.stream.map_or("not used".to_string(), |s| s.name().to_string());
        let _ = writeln!(o, "  {:<20} {:<32} {:>9} msgs  [{role}]", c.topic, c.schema, c.messages);
    }
    o.push_str("\nstreams:\n");
    for s in &r.streams {
        let rate = s.mean_rate_hz().map_or("-".to_string(), |h| format!("{h:.2} Hz"));
        let by = if s.by_type { " (found by type)" } else { "" };
        let _ = writeln!(o, "  {:<13} {}{by}: {} msgs, mean {rate}", s.stream.name(), s.topic, s.count);
        if s.count == 0 {
            o.push_str("      no messages at all\n");
        }
        if s.gap_count > 0 {
            let kind = match s.stream {
                Stream::GnssFix => "dropouts",
                Stream::ScannerLine => "scanner gaps",
                _ => "INS gaps",
            };
            let _ = writeln!(o, "      {} {kind}, {:.3} s in all:", s.gap_count, s.gap_total_s);
            for g in s.gaps.iter().take(SHOWN) {
                let _ = writeln!(
                    o,
                    "        {:.3} s after message {} at {}",
                    g.duration_s(),
                    g.before_index,
                    fmt_stamp(g.from)
                );
            }
        }
        if s.no_fix_run_count > 0 {
            let _ = writeln!(o, "      {} no-fix runs:", s.no_fix_run_count);
            for n in s.no_fix_runs.iter().take(SHOWN) {
                let _ =
                    writeln!(o, "        {} messages from message {} at {}", n.count, n.first_index, fmt_stamp(n.from));
            }
        }
        if !s.status_counts.is_empty() {
            let _ = writeln!(o, "      fix status counts: {:?}", s.status_counts);
        }
    }
    for stream in Stream::ALL {
        if !r.streams.iter().any(|s| s.stream == stream) {
            let _ = writeln!(o, "  {:<13} absent (no {} channel)", stream.name(), stream.default_topic());
        }
    }
    o.push_str("\nmetadata:\n");
    if r.metadata.records.is_empty() {
        o.push_str("  none\n");
    }
    for (name, values) in &r.metadata.records {
        let pairs: Vec<String> = values.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let _ = writeln!(o, "  {name}: {}", pairs.join(", "));
    }
    for n in &r.notes {
        let _ = writeln!(o, "note: {n}");
    }
    if r.has_problems() {
        let total: u64 = r.problem_counts.values().sum();
        let _ = writeln!(o, "\nproblems ({total}: {:?}):", r.problem_counts);
        for p in r.problems.iter().take(SHOWN) {
            let _ = writeln!(o, "  {p}");
        }
        if r.problems.len() > SHOWN {
            let _ = writeln!(o, "  … {} more (use --json for the list)", total - SHOWN as u64);
        }
    } else {
        o.push_str("\nno problems found\n");
    }
    o
}

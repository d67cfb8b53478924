//! Tape read throughput and memory (issue 4): dovetail's reader (decode, check, merge by stamp)
//! against plain message iteration with the `mcap` crate (its sans-io linear reader over the
//! same file, records parsed, payloads untouched) on synthetic tapes written by `TapeWriter`:
//! 50 Hz IMU + INS fix + velocity, 1 Hz GNSS, 70 lines/s of 256-pixel mono16, zstd chunks;
//! 10 minutes and 1 hour. Prints messages/s, the ratio (target ≥ 80 %), and the peak resident
//! memory (VmHWM) of a fresh process reading each tape once, for both lengths:
//! it must not grow with the tape's length.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};

use dovetail::tape::{ReadOptions, Tape, WriterOptions};

#[path = "../tests/it/tape/fixtures.rs"]
mod fixtures;

/// Reads the tape with dovetail; returns the messages delivered.
fn read_dovetail(path: &Path) -> u64 {
    let tape = Tape::open(path, &ReadOptions::default()).expect("open");
    let mut stream = tape.messages().expect("stream");
    let n = stream.by_ref().count() as u64;
    assert!(!stream.data_loss(), "{:?}", stream.problems());
    n
}

/// Plain iteration over the message records with the mcap crate; returns the count.
fn read_plain(path: &Path) -> u64 {
    let mut file = BufReader::with_capacity(1 << 20, File::open(path).expect("open"));
    let mut reader = LinearReader::new();
    let mut n = 0;
    let mut bytes = 0usize;
    while let Some(event) = reader.next_event() {
        match event.expect("read") {
            LinearReadEvent::ReadRequest(need) => {
                let got = file.read(reader.insert(need)).expect("read");
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                if let Ok(mcap::records::Record::Message { header, data }) = mcap::parse_record(opcode, data) {
                    n += 1;
                    bytes += data.len() + header.channel_id as usize;
                }
            }
        }
    }
    std::hint::black_box(bytes);
    n
}

fn status_kb(key: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// Peak resident memory (VmHWM, kB) of a fresh process that reads `path` once with the
/// reader `mode` (`dovetail` or `plain`), and of one that only starts (the baseline).
fn peak_of_child(path: &Path, mode: &str) -> u64 {
    let exe = std::env::current_exe().expect("own path");
    let out = std::process::Command::new(exe)
        .env("TAPE_READ_CHILD", path)
        .env("TAPE_READ_MODE", mode)
        .output()
        .expect("run child");
    let text = String::from_utf8_lossy(&out.stdout);
    text.trim().parse().unwrap_or_else(|_| panic!("child said {text:?}, {}", String::from_utf8_lossy(&out.stderr)))
}

/// CPU time (user + system, all threads) the process has used so far, s.
fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name `(…)`: state is field 3, utime 14 and stime 15 (clock ticks).
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let f: Vec<f64> = after.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    // `after` starts at field 3 (the state letter, not a number), so utime is f[10], stime f[11].
    (f.get(10).copied().unwrap_or(0.0) + f.get(11).copied().unwrap_or(0.0)) / 100.0
}

/// CPU seconds per run of `f`, over `runs` runs.
fn cpu_per_run(runs: usize, f: impl Fn() -> u64) -> f64 {
    let c0 = cpu_s();
    for _ in 0..runs {
        std::hint::black_box(f());
    }
    (cpu_s() - c0) / runs as f64
}

/// Best wall time of `runs` runs.
fn best(runs: usize, f: impl Fn() -> u64) -> (Duration, u64) {
    let mut best = Duration::MAX;
    let mut n = 0;
    for _ in 0..runs {
        let t = Instant::now();
        n = f();
        best = best.min(t.elapsed());
    }
    (best, n)
}

fn bench(c: &mut Criterion) {
    // TAPE_READ_DIR keeps the tapes (for profiling); by default they go to a temporary folder.
    let temp = tempfile::tempdir().expect("temp dir");
    let dir = std::env::var_os("TAPE_READ_DIR").map_or_else(|| temp.path().to_path_buf(), std::path::PathBuf::from);
    let tapes: Vec<(&str, std::path::PathBuf)> = [("10 min", 600.0), ("1 h", 3600.0)]
        .into_iter()
        .map(|(label, seconds)| {
            let path = dir.join(format!("{}.mcap", label.replace(' ', "")));
            let t = Instant::now();
            fixtures::Flight { seconds, ..fixtures::Flight::default() }.write(&path, &WriterOptions::default());
            let mb = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0) as f64 / 1e6;
            println!("tape_read: wrote the {label} tape ({mb:.1} MB) in {:.1} s", t.elapsed().as_secs_f64());
            (label, path)
        })
        .collect();
    for (label, path) in &tapes {
        let (t_plain, n_plain) = best(3, || read_plain(path));
        let (t_dove, n_dove) = best(3, || read_dovetail(path));
        assert_eq!(n_plain, n_dove, "both read every message");
        let rate = |t: Duration| n_dove as f64 / t.as_secs_f64();
        let cpu_dove = cpu_per_run(3, || read_dovetail(path));
        let cpu_plain = cpu_per_run(3, || read_plain(path));
        println!(
            "tape_read {label}: CPU per message (all threads): dovetail {:.3} us, plain {:.3} us; load average {}",
            1e6 * cpu_dove / n_dove as f64,
            1e6 * cpu_plain / n_dove as f64,
            std::fs::read_to_string("/proc/loadavg").unwrap_or_default().split_whitespace().next().unwrap_or("?")
        );
        let idle = peak_of_child(path, "idle");
        let peak_dove = peak_of_child(path, "dovetail");
        let peak_plain = peak_of_child(path, "plain");
        println!(
            "tape_read {label}: {n_dove} messages; dovetail {:.0} msg/s, plain mcap iteration {:.0} msg/s, \
             ratio {:.1} % (target >= 80 %)",
            rate(t_dove),
            rate(t_plain),
            100.0 * t_plain.as_secs_f64() / t_dove.as_secs_f64()
        );
        let mb = |kb: u64| kb as f64 / 1024.0;
        println!(
            "tape_read {label}: peak RSS (VmHWM) of a process reading the tape once: dovetail {:.1} MB, plain {:.1} MB, \
             a process that reads nothing {:.1} MB",
            mb(peak_dove),
            mb(peak_plain),
            mb(idle)
        );
        if std::env::var_os("TAPE_READ_QUICK").is_some() {
            continue;
        }
        let mut g = c.benchmark_group(format!("tape_read/{}", label.replace(' ', "")));
        g.sample_size(10).measurement_time(Duration::from_secs(8)).throughput(Throughput::Elements(n_dove));
        g.bench_function("dovetail", |b| b.iter(|| read_dovetail(path)));
        g.bench_function("mcap_plain", |b| b.iter(|| read_plain(path)));
        g.finish();
    }
}

fn main() {
    if let Some(path) = std::env::var_os("TAPE_READ_CHILD") {
        let path = Path::new(&path);
        match std::env::var("TAPE_READ_MODE").as_deref() {
            Ok("dovetail") => drop(read_dovetail(path)),
            Ok("plain") => drop(read_plain(path)),
            _ => {}
        }
        println!("{}", status_kb("VmHWM:"));
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    bench(&mut c);
    c.final_summary();
}

//! Benchmark: the whole LASERNAV II trade study (every case, 4 h at 1 s steps) on the committed
//! `pipelines/lasernav-study.toml`; the figure is "under 2 s in release mode".

use criterion::{criterion_group, criterion_main, Criterion};
use dovetail::ins::LasernavParams;
use dovetail::study::{run_study, StudyConfig};

fn bench(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/lasernav-study.toml");
    let config = StudyConfig::load(&path).expect("committed study file");
    let params = LasernavParams::builtin();
    let r = run_study(&config, &params).expect("study runs");
    println!("whole study: {} cases × {} steps in {:.3} s", r.cases.len(), r.steps, r.elapsed_s);
    let mut g = c.benchmark_group("study");
    g.sample_size(10);
    g.bench_function("lasernav-study (all cases, 4 h at 1 s)", |b| {
        b.iter(|| run_study(&config, &params).expect("study runs"))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

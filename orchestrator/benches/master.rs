//! Master overhead per communication step with N trivial in-memory units (N = 1, 4, 16):
//! a chain of gains (`y = u`), each fed by the previous one, Gauss–Seidel and Jacobi.
//! The units do nothing, so the time is the master's: propagating, setting, stepping,
//! getting and bookkeeping. Per step = the reported time / 10 000.

use std::path::Path;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use orchestrator::spec::SystemSpec;
use orchestrator::test_units::Gain;
use orchestrator::{RunOptions, System, Unit, UnitError};

const STEPS: u64 = 10_000;

fn chain(n: usize, algorithm: &str) -> System {
    let mut text = format!(
        "[experiment]\nstop_time = {}\nstep = 1e-3\nalgorithm = \"{algorithm}\"\noutput_interval = 1.0\n",
        STEPS as f64 * 1e-3
    );
    for i in 0..n {
        text.push_str(&format!("[[units]]\nname = \"U{i}\"\nfmu = \"gain\"\n"));
    }
    for i in 1..n {
        text.push_str(&format!(
            "[[connections]]\nfrom = \"U{}.y\"\nto = \"U{i}.u\"\n",
            i - 1
        ));
    }
    let spec = SystemSpec::from_toml_str(&text, Path::new("bench.toml")).unwrap();
    let mut loader =
        |s: &orchestrator::spec::UnitSpec, _: &Path| -> Result<Box<dyn Unit>, UnitError> {
            Ok(Box::new(Gain::new(&s.name, 1.0, 1.0)))
        };
    System::build(spec, Path::new("."), "bench.toml", &mut loader).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("master_step");
    group.sample_size(20);
    group.throughput(Throughput::Elements(STEPS));
    // "untimed": without the per-unit doStep timing (two clock reads per unit and step).
    for (label, algorithm, untimed) in [
        ("gauss-seidel", "gauss-seidel", false),
        ("jacobi", "jacobi", false),
        ("gauss-seidel-untimed", "gauss-seidel", true),
    ] {
        for n in [1usize, 4, 16] {
            group.bench_with_input(BenchmarkId::new(label, n), &n, |b, &n| {
                b.iter_batched(
                    || chain(n, algorithm),
                    |mut sys| {
                        sys.run(RunOptions {
                            no_unit_timing: untimed,
                            ..Default::default()
                        })
                        .unwrap()
                    },
                    criterion::BatchSize::LargeInput,
                )
            });
        }
    }
    group.finish();
}

#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(benches, super::bench);
}
use group::benches;
criterion_main!(benches);

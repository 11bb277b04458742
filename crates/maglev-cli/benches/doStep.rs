//! `cargo bench --bench doStep` (criterion): per packaged FMU, one communication step at
//! `h = 1e-4 s` through the C ABI of its `.fmu` — `fmi2SetReal` of every Real input (at its
//! start value), `fmi2DoStep`, `fmi2GetReal` of every Real output — and `fmi2DoStep` alone;
//! per plant/controller pair wired by name, one step of the Jacobi closed loop (2 × GetReal,
//! 2 × SetReal, 2 × DoStep). Real-time factor = 1e-4 s ÷ the time per closed-loop step.
//! `maglev bench` prints the full table with the alternatives and ratios.
//! Build and package first: `cargo run --release --bin maglev -- fmu`.

use criterion::{criterion_group, criterion_main, Criterion};
use maglev_cli::abi::{self, Loaded, Slave};
use maglev_cli::bench::{self, H};
use std::hint::black_box;

fn libs() -> Vec<Loaded> {
    let paths = abi::packaged_fmus(&maglev_cli::package::fmu_dir());
    if paths.is_empty() {
        eprintln!("no .fmu in target/fmu: run `cargo run --release --bin maglev -- fmu` first");
    }
    paths.iter().map(|p| abi::load(p).expect("load")).collect()
}

fn step(c: &mut Criterion) {
    for lib in &libs() {
        let (vin, xin, vout) = bench::io(lib);
        let mut y = vec![0.0; vout.len()];
        let mut g = c.benchmark_group(lib.id().to_string());
        g.bench_function("SetReal+DoStep+GetReal", |b| {
            let s = Slave::new(lib, "criterion", false).unwrap();
            s.initialize(0.0).unwrap();
            let mut t = 0.0;
            b.iter(|| {
                assert_eq!(s.set_real(&vin, &xin), abi::OK);
                assert_eq!(s.do_step(t, H), abi::OK);
                assert_eq!(s.get_real(&vout, &mut y), abi::OK);
                t += H;
                black_box(&y);
            })
        });
        g.bench_function("DoStep", |b| {
            let s = Slave::new(lib, "criterion", false).unwrap();
            s.initialize(0.0).unwrap();
            let mut t = 0.0;
            b.iter(|| {
                assert_eq!(s.do_step(t, H), abi::OK);
                t += H;
            })
        });
        g.finish();
    }
}

fn closed_loop(c: &mut Criterion) {
    let libs = libs();
    for (i, j) in bench::closed_loop_pairs(&libs) {
        let (a, b_) = (&libs[i], &libs[j]);
        c.bench_function(&format!("closed-loop/{}+{}", a.id(), b_.id()), |b| {
            let mut cl = bench::ClosedLoop::new(a, b_, &[]).unwrap();
            let mut t = 0.0;
            b.iter(|| {
                assert!(cl.step(t, H), "closed loop failed at t = {t}");
                t += H;
            })
        });
    }
}

criterion_group!(benches, step, closed_loop);
criterion_main!(benches);

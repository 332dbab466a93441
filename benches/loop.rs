//! Benchmarks of the sampled loop (issue: foundation). Run: `cargo bench --bench loop`.
//!
//! - one 1 ms sample of the slave side in free motion (far field) and in contact;
//! - the whole default 3 s run (3000 samples) on E = 10 GPa.

use nanotele::environment::{Environment, afm::AfmEnvironment};
use nanotele::physics::slave::SlaveSide;
use nanotele::scenario::Scenario;
use nanotele::sim::run_indentation;

fn main() {
    divan::main();
}

/// A slave side settled in free motion, 5 nm from the surface.
#[divan::bench]
fn slave_sample_free_motion(bencher: divan::Bencher) {
    let s = Scenario::default();
    let mut sl = SlaveSide::from_scenario(&s);
    sl.settle(5e-9);
    bencher.bench_local(|| sl.advance(divan::black_box(5e-9)).unwrap());
}

/// A slave side pressed about 2 nm into the 10 GPa sample (a default-run state).
#[divan::bench]
fn slave_sample_in_contact(bencher: divan::Bencher) {
    let s = Scenario::default();
    let mut env = AfmEnvironment::new(&s);
    // walk the command into contact and let it settle there
    let x_target = 0.029; // master position [m] that indents by about 2 nm
    for k in 0..2000 {
        let x = x_target * (k as f64 / 1500.0).min(1.0);
        env.step(x, 0.0).unwrap();
    }
    assert!(env.penetration() > 1.5e-9);
    let u = s.scaling.position * x_target;
    bencher.bench_local(|| env.slave.advance(divan::black_box(u)).unwrap());
}

/// The whole default run: 3 s of the indentation task at 1 kHz.
#[divan::bench(sample_count = 20)]
fn default_run_3_s() -> usize {
    run_indentation(&Scenario::default()).rows.len()
}

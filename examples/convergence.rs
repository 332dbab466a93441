//! Convergence study of the slave-side integrator (evidence for `docs/model.md`).
//!
//! The slave side is driven by a sample-held command that ramps at 15 nm/s (the default task's
//! approach speed, scaled) through snap-in, into about 2.5 nm of contact on E = 10 GPa, and back
//! out through pull-off. The sampled tip force of each sub-step size is compared with a reference
//! at a much finer step (ETD2 at 2.5 ns, itself checked against classical RK4 at 1 ns on the
//! snap-in window).
//!
//! Run: `cargo run --release --example convergence`

use nanotele::integrate::rk4_step;
use nanotele::physics::slave::SlaveSide;
use nanotele::scenario::Scenario;
use std::time::Instant;

fn command(k: usize, t: f64) -> f64 {
    // up from 9 nm at 15 nm/s for 0.6 s, then back at the same speed
    let tk = k as f64 * t;
    let up = 0.6;
    if tk < up {
        9e-9 + 15e-9 * tk
    } else {
        9e-9 + 15e-9 * (2.0 * up - tk)
    }
}

fn run(max_substep: f64, far_field: f64, samples: usize) -> (Vec<f64>, f64) {
    let mut s = Scenario::default();
    s.sampling.max_substep_s = max_substep;
    s.sampling.far_field_m = far_field;
    let mut slave = SlaveSide::from_scenario(&s);
    slave.settle(command(0, s.period_s()));
    let t = s.period_s();
    let start = Instant::now();
    let f = (0..samples)
        .map(|k| slave.advance(command(k, t)).expect("finite").tip_force)
        .collect();
    (f, start.elapsed().as_secs_f64())
}

fn main() {
    let samples = 1200;
    let (reference, tr) = run(2.5e-9, f64::INFINITY, samples);
    let peak = reference.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    println!(
        "reference: ETD2 2.5 ns, {samples} samples, peak |F_e| = {:.2} nN, {tr:.1} s",
        peak * 1e9
    );
    println!(
        "{:>10} {:>10} {:>14} {:>12} {:>10}",
        "substep", "far_field", "max err/peak", "rms err/peak", "time [ms]"
    );
    let mut prev: Option<f64> = None;
    for &(dt, far) in &[
        (800e-9, f64::INFINITY),
        (400e-9, f64::INFINITY),
        (200e-9, f64::INFINITY),
        (100e-9, f64::INFINITY),
        (50e-9, f64::INFINITY),
        (25e-9, f64::INFINITY),
        (50e-9, 1e-9),
        (50e-9, 2e-9),
        (50e-9, 4e-9),
        (100e-9, 2e-9),
        (200e-9, 2e-9),
    ] {
        let (f, time) = run(dt, far, samples);
        let errs: Vec<f64> = f
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs() / peak)
            .collect();
        let max = errs.iter().fold(0.0f64, |m, e| m.max(*e));
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        let order = match prev {
            Some(p) if far.is_infinite() => format!("  order {:.2}", (p / rms).log2()),
            _ => String::new(),
        };
        if far.is_infinite() {
            prev = Some(rms);
        }
        println!(
            "{:>8.0}ns {:>10} {:>14.2e} {:>12.2e} {:>10.1}{order}",
            dt * 1e9,
            if far.is_finite() {
                format!("{:.0} nm", far * 1e9)
            } else {
                "off".into()
            },
            max,
            rms,
            time * 1e3
        );
    }
    // RK4 check of the reference on the snap-in window
    let s = Scenario::default();
    let t = s.period_s();
    let mut slave = SlaveSide::from_scenario(&s);
    let mut ref_slave = SlaveSide::from_scenario(&Scenario {
        sampling: nanotele::scenario::SamplingParams {
            max_substep_s: 2.5e-9,
            far_field_m: f64::INFINITY,
            ..s.sampling
        },
        ..s
    });
    ref_slave.settle(command(0, t));
    let n = 1000; // 1 ns
    let mut worst = 0.0f64;
    for k in 0..samples.min(700) {
        let u = command(k, t);
        let r = ref_slave.advance(u).expect("finite");
        if k < 80 {
            // skip RK4 until near the surface: copy the reference state
            slave.state = ref_slave.state;
            continue;
        }
        let rhs = |_t: f64, z: &nalgebra::Vector4<f64>| slave.rhs(z, u);
        let mut z = slave.state;
        for i in 0..n {
            z = rk4_step(&rhs, i as f64, &z, t / n as f64);
        }
        slave.state = z;
        if k >= 80 {
            worst = worst.max((slave.tip_force() - r.tip_force).abs() / peak);
        }
        if k == 120 {
            break;
        }
    }
    println!("RK4 1 ns vs ETD2 2.5 ns over samples 80-120 (snap-in): max err/peak {worst:.2e}");
}

//! Convergence study of the slave-side integrator (the evidence in `docs/model.md`).
//!
//! The slave side is driven by a sample-held command (1 kHz) that ramps at 15 nm/s (the default
//! task's approach speed, scaled) from rest at 9 nm, through the snap-in, into about 2.5 nm of
//! contact on E = 10 GPa and back out through the pull-off. The sampled tip force of each
//! setting is compared with a reference: fine ETD2 everywhere at 2.5 ns (itself checked against
//! classical RK4 at 1 ns over the snap-in window).
//!
//! The whole default 3 s run (closed loop: operator, device, encoder) is compared with the
//! same run ten times finer, for each integrator (the default since issue 14b: tabulated fine steps and long steps in contact); and, since
//! the closed loop carries the snap-in's phase lottery into the rest of the run, each of the
//! two again with its coarse or fine step shortened by 1-3 % (a different draw of that lottery
//! at the same accuracy): the spread of "rms rest" over those draws is what a single run's
//! value means.
//!
//! Run: `cargo run --release --example convergence` (everything, a few minutes), or
//! `cargo run --release --example convergence -- whole-run [NAME] [--scenario FILE]` (only the
//! whole-run rows and the draws; NAME filters the integrators, FILE replaces the default
//! scenario, e.g. `scenarios/paper-1gpa.toml`).

use nanotele_core::integrate::rk4_step;
use nanotele_core::physics::slave::{Integration, SlaveSide};
use nanotele_core::scenario::Scenario;
use std::time::Instant;

const SAMPLES: usize = 1200;

fn command(k: usize, t: f64) -> f64 {
    let tk = k as f64 * t;
    let up = 0.6;
    if tk < up {
        9e-9 + 15e-9 * tk
    } else {
        9e-9 + 15e-9 * (2.0 * up - tk)
    }
}

fn slave(settings: Integration) -> SlaveSide {
    let s = Scenario::default();
    let mut sl = SlaveSide::from_scenario(&s);
    sl = SlaveSide::new(
        sl.stage,
        sl.cantilever,
        sl.law,
        sl.meniscus,
        sl.gap,
        settings,
    );
    sl.settle(command(0, settings.period));
    sl
}

fn run(settings: Integration) -> (Vec<f64>, f64, u64) {
    let mut sl = slave(settings);
    let start = Instant::now();
    let mut steps = 0u64;
    let f = (0..SAMPLES)
        .map(|k| {
            let r = sl.advance(command(k, settings.period)).expect("finite");
            steps += r.substeps as u64;
            r.tip_force
        })
        .collect();
    (f, start.elapsed().as_secs_f64(), steps)
}

fn compare(
    name: &str,
    f: &[f64],
    reference: &[f64],
    peak: f64,
    time: f64,
    steps: u64,
) -> (f64, f64) {
    let errs: Vec<f64> = f
        .iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs() / peak)
        .collect();
    let (imax, max) = errs
        .iter()
        .enumerate()
        .fold((0, 0.0f64), |m, (i, e)| if *e > m.1 { (i, *e) } else { m });
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    let over = errs.iter().filter(|e| **e > 5e-3).count();
    // the rms without the samples beyond 0.5 % (the snap-in's bounce, whose error is the
    // phase lottery described in docs/model.md), and the largest of those left
    let rest: Vec<f64> = errs.iter().copied().filter(|e| *e <= 5e-3).collect();
    let rms_rest = (rest.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    let max_rest = rest.iter().fold(0.0f64, |m, e| m.max(*e));
    println!(
        "{name:<50} {max:>9.2e} (k={imax:>4}) {rms:>9.2e} {over:>5} {rms_rest:>9.2e} {max_rest:>9.2e} {:>9.1} {:>10}",
        time * 1e3,
        steps
    );
    (rms, rms_rest)
}

/// The scenario ten times finer in every integration setting (the criterion).
fn ten_times_finer(s0: &Scenario) -> Scenario {
    let mut s10 = s0.clone();
    s10.sampling.coarse_substep_s /= 10.0;
    s10.sampling.max_substep_s /= 10.0;
    s10.sampling.stiffness_tolerance_n_per_m /= 10.0;
    s10.sampling.stiffness_grid_n_per_m /= 10.0;
    s10.sampling.long_substep_s /= 10.0;
    s10.sampling.fine_table_substep_s /= 10.0;
    s10
}

/// The whole default run (loop, operator, encoder) of `s0` against the same run 10x finer:
/// (rms, rms rest, rms outside the snap-in's samples 630-660).
fn whole_run(name: &str, s0: &Scenario) -> (f64, f64, f64) {
    let t0 = Instant::now();
    let a = nanotele_core::sim::run_indentation(s0);
    let ta = t0.elapsed().as_secs_f64();
    let b = nanotele_core::sim::run_indentation(&ten_times_finer(s0));
    let fa: Vec<f64> = a.rows.iter().map(|r| r.tip_force_n).collect();
    let fb: Vec<f64> = b.rows.iter().map(|r| r.tip_force_n).collect();
    let pk = fb.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    let (rms, rest) = compare(name, &fa, &fb, pk, ta, 0);
    // away from the snap-in's lottery: the samples before 630 and after 660
    let far: Vec<f64> = fa
        .iter()
        .zip(&fb)
        .enumerate()
        .filter(|(k, _)| !(630..=660).contains(k))
        .map(|(_, (a, b))| ((a - b) / pk).powi(2))
        .collect();
    let far = (far.iter().sum::<f64>() / far.len() as f64).sqrt();
    println!("{:>50} rms outside k = 630-660: {far:.2e}", "");
    (rms, rest, far)
}

/// The whole-run rows, and the draws of the snap-in lottery: each integrator with the coarse
/// or the fine step 1-3 % shorter (integration just as fine). With tabulated fine steps
/// (40 per coarse step) a fine step 1 % or 2 % shorter gives the same 41 steps, so their fine
/// draws are 1, 3 and 5 % shorter (41, 42 and 43 steps); the explicit fine steps are drawn
/// both ways. `whole-run NAME` runs only the integrators whose name contains NAME.
fn whole_runs() {
    let mut rows = vec![];
    let only: Option<String> = std::env::args()
        .skip_while(|a| a != "whole-run")
        .nth(1)
        .filter(|a| !a.starts_with("--"));
    let long = nanotele_core::physics::slave::LONG_SUBSTEP_S;
    let tab = nanotele_core::physics::slave::FINE_TABLE_SUBSTEP_S;
    let (old, new) = ([0.99, 0.98, 0.97], [0.99, 0.97, 0.95]);
    for (name, long, fine_table, fines) in [
        ("explicit fine (before 14b)", 0.0, 0.0, old),
        ("explicit fine, draws 1/3/5 %", 0.0, 0.0, new),
        ("tabulated fine 250 ns", 0.0, tab, new),
        ("tabulated fine 500 ns", 0.0, 500e-9, new),
        ("tabulated fine 1 us", 0.0, 1e-6, new),
        ("long 100 us, explicit fine", long, 0.0, old),
        ("long 100 us, tabulated fine", long, tab, new),
    ] {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let mut s0 = base_scenario();
        s0.sampling.long_substep_s = long;
        s0.sampling.fine_table_substep_s = fine_table;
        let mut rest = vec![whole_run(&format!("{name}: 3 s run vs 10x finer"), &s0)];
        let draws = [(0.99, 1.0), (0.98, 1.0), (0.97, 1.0)]
            .into_iter()
            .chain(fines.map(|f| (1.0, f)));
        for (coarse, fine) in draws {
            let mut s = s0.clone();
            s.sampling.coarse_substep_s *= coarse;
            s.sampling.max_substep_s *= fine;
            s.sampling.fine_table_substep_s *= fine;
            rest.push(whole_run(
                &format!("  draw: coarse x {coarse}, fine x {fine}"),
                &s,
            ));
        }
        rows.push((name, rest));
    }
    println!("rms rest (and rms outside k = 630-660) of the whole run over the 7 draws:");
    for (name, draws) in rows {
        let stats = |mut v: Vec<f64>| {
            let first = v[0];
            v.sort_by(f64::total_cmp);
            format!(
                "unperturbed {first:.2e}, min {:.2e}, median {:.2e}, max {:.2e}",
                v[0],
                v[v.len() / 2],
                v[v.len() - 1]
            )
        };
        println!(
            "  {name:<30} rest: {}",
            stats(draws.iter().map(|d| d.1).collect())
        );
        println!(
            "  {:<30} outside: {}",
            "",
            stats(draws.iter().map(|d| d.2).collect())
        );
    }
}

/// The whole-run rows' scenario: the default, or the file after `--scenario` (e.g.
/// `scenarios/paper-1gpa.toml`); its integration settings are replaced row by row.
fn base_scenario() -> Scenario {
    let file = std::env::args().skip_while(|a| a != "--scenario").nth(1);
    match file {
        Some(f) => Scenario::from_file(std::path::Path::new(&f)).expect("a valid scenario file"),
        None => Scenario::default(),
    }
}

fn main() {
    if std::env::args().any(|a| a == "whole-run") {
        whole_runs();
        return;
    }
    let base = Integration::from_scenario(&Scenario::default());
    let all_fine = |dt: f64| Integration {
        max_substep: dt,
        coarse_substep: dt,
        stiffness_tolerance: -1.0,
        fine_zone: 0.0,
        far_field: f64::INFINITY,
        long_substep: 0.0,
        ..base
    };
    let (reference, tr, _) = run(all_fine(2.5e-9));
    let peak = reference.iter().fold(0.0f64, |m, f| m.max(f.abs()));
    println!(
        "reference: fine ETD2 at 2.5 ns everywhere, {SAMPLES} samples, peak |F_e| = {:.2} nN, {tr:.1} s",
        peak * 1e9
    );
    println!(
        "{:<50} {:>9} {:>8} {:>9} {:>5} {:>9} {:>9} {:>9} {:>10}",
        "setting",
        "max/peak",
        "",
        "rms/peak",
        ">0.5%",
        "rms rest",
        "max rest",
        "time ms",
        "substeps"
    );
    println!("-- fine ETD2 everywhere (order from rms):");
    let mut prev: Option<f64> = None;
    for dt in [800e-9, 200e-9, 50e-9, 25e-9] {
        let (f, time, steps) = run(all_fine(dt));
        let (rms, _) = compare(
            &format!("fine {:.0} ns", dt * 1e9),
            &f,
            &reference,
            peak,
            time,
            steps,
        );
        if let Some(p) = prev {
            println!("{:>44} order {:.2}", "", (p / rms).log2());
        }
        prev = Some(rms);
    }
    println!(
        "-- coarse steps with tabulated stiffness, explicit fine steps at events (no long steps, before issue 14b):"
    );
    for (coarse, fine, tol, grid, zone) in [
        (10e-6, 50e-9, 2.0, 0.5, 0.0),
        (10e-6, 50e-9, 2.0, 0.5, 0.3e-9),
        (10e-6, 25e-9, 2.0, 0.5, 0.3e-9),
        (10e-6, 25e-9, 2.0, 0.5, 0.5e-9),
        (10e-6, 10e-9, 2.0, 0.5, 0.3e-9),
        (20e-6, 25e-9, 2.0, 0.5, 0.3e-9),
        (5e-6, 25e-9, 1.0, 0.5, 0.3e-9),
        (10e-6, 25e-9, 0.5, 0.5, 0.3e-9),
        (10e-6, 25e-9, 8.0, 0.5, 0.3e-9),
        (10e-6, 25e-9, 2.0, 2.0, 0.3e-9),
    ] {
        let set = Integration {
            coarse_substep: coarse,
            max_substep: fine,
            stiffness_tolerance: tol,
            stiffness_grid: grid,
            fine_zone: zone,
            far_field: f64::INFINITY,
            long_substep: 0.0,
            fine_table_substep: 0.0,
            ..base
        };
        let (f, time, steps) = run(set);
        compare(
            &format!(
                "coarse {:.0} us, fine {:.0} ns, tol {tol}, grid {grid}, zone {:.1} nm",
                coarse * 1e6,
                fine * 1e9,
                zone * 1e9
            ),
            &f,
            &reference,
            peak,
            time,
            steps,
        );
    }
    println!(
        "-- tabulated fine steps (issue 14b; explicit fine 25 ns at their events, zone 0.3 nm):"
    );
    for (ft, coarse, long, tol, grid) in [
        (100e-9, 10e-6, 0.0, 2.0, 0.5),
        (250e-9, 10e-6, 0.0, 2.0, 0.5),
        (500e-9, 10e-6, 0.0, 2.0, 0.5),
        (1e-6, 10e-6, 0.0, 2.0, 0.5),
        (250e-9, 20e-6, 0.0, 2.0, 0.5),
        (250e-9, 5e-6, 0.0, 1.0, 0.5),
        (250e-9, 10e-6, 0.0, 1.0, 0.5),
        (250e-9, 10e-6, 0.0, 8.0, 0.5),
        (250e-9, 10e-6, 0.0, 2.0, 2.0),
        (250e-9, 10e-6, 1e-4, 2.0, 0.5),
    ] {
        let (f, time, steps) = run(Integration {
            fine_table_substep: ft,
            coarse_substep: coarse,
            long_substep: long,
            stiffness_tolerance: tol,
            stiffness_grid: grid,
            far_field: f64::INFINITY,
            ..base
        });
        compare(
            &format!(
                "tab. fine {:.0} ns, coarse {:.0} us, tol {tol}, grid {grid}{}",
                ft * 1e9,
                coarse * 1e6,
                if long > 0.0 { ", long 100 us" } else { "" }
            ),
            &f,
            &reference,
            peak,
            time,
            steps,
        );
    }
    if std::env::args().any(|a| a == "tabulated") {
        return;
    }
    println!("-- long steps (coarse 10 us, explicit fine 25 ns, tol 2, grid 0.5 inside them):");
    for (long, zone, tol) in [
        (1e-3, 0.3e-9, 2.0),
        (1e-3, 0.0, 2.0),
        (1e-3, 0.1e-9, 2.0),
        (1e-3, 0.3e-9, 1.0),
        (0.5e-3, 0.3e-9, 2.0),
        (0.1e-3, 0.3e-9, 2.0),
    ] {
        let (f, time, steps) = run(Integration {
            long_substep: long,
            fine_zone: zone,
            stiffness_tolerance: tol,
            far_field: f64::INFINITY,
            fine_table_substep: 0.0,
            ..base
        });
        compare(
            &format!(
                "long {:.0} us, zone {:.1} nm, tol {tol}",
                long * 1e6,
                zone * 1e9
            ),
            &f,
            &reference,
            peak,
            time,
            steps,
        );
    }
    println!("-- far field (whole sample in one step beyond h - a0 > d), default steps:");
    for (far, long) in [
        (1e-9, 0.0),
        (2e-9, 0.0),
        (4e-9, 0.0),
        (1e-9, 1e-3),
        (2e-9, 1e-3),
        (4e-9, 1e-3),
    ] {
        let (f, time, steps) = run(Integration {
            far_field: far,
            long_substep: long,
            ..base
        });
        compare(
            &format!(
                "far field {:.0} nm, {}",
                far * 1e9,
                if long > 0.0 {
                    "long steps"
                } else {
                    "no long steps"
                }
            ),
            &f,
            &reference,
            peak,
            time,
            steps,
        );
    }
    // ten times finer than each integrator, as the criterion asks
    let (long, tab) = (
        nanotele_core::physics::slave::LONG_SUBSTEP_S,
        nanotele_core::physics::slave::FINE_TABLE_SUBSTEP_S,
    );
    for (name, long, tab) in [
        ("long 100 us, explicit fine", long, 0.0),
        ("explicit fine (before 14b)", 0.0, 0.0),
        ("tabulated fine 250 ns (default)", 0.0, tab),
        ("long 100 us, tabulated fine", long, tab),
    ] {
        let b = Integration {
            long_substep: long,
            fine_table_substep: tab,
            ..base
        };
        let (fd, _, _) = run(b);
        let finer = Integration {
            coarse_substep: b.coarse_substep / 10.0,
            max_substep: b.max_substep / 10.0,
            stiffness_tolerance: b.stiffness_tolerance / 10.0,
            stiffness_grid: b.stiffness_grid / 10.0,
            long_substep: b.long_substep / 10.0,
            fine_table_substep: b.fine_table_substep / 10.0,
            ..b
        };
        let (f10, t10, s10) = run(finer);
        compare(
            &format!("{name} vs 10x finer (not vs reference)"),
            &fd,
            &f10,
            peak,
            t10,
            s10,
        );
    }

    // the whole default run (loop, operator, encoder) against the same run 10x finer, and
    // the draws of the snap-in lottery
    whole_runs();

    // RK4 at 1 ns against the reference over the snap-in window
    let mut a = slave(all_fine(2.5e-9));
    let mut b = slave(all_fine(2.5e-9));
    let t = base.period;
    let mut worst = 0.0f64;
    for k in 0..130 {
        let u = command(k, t);
        let r = a.advance(u).expect("finite");
        if k < 80 {
            b.state = a.state;
            continue;
        }
        let rhs = |_t: f64, z: &nalgebra::Vector4<f64>| b.rhs(z, u);
        let mut z = b.state;
        let n = 1_000_000 / 1000;
        for i in 0..n {
            z = rk4_step(&rhs, i as f64, &z, t / n as f64);
        }
        b.state = z;
        worst = worst.max((b.tip_force() - r.tip_force).abs() / peak);
    }
    println!(
        "RK4 at 1 ns vs the reference, samples 80-130 (snap-in near k = 95): max err/peak {worst:.2e}"
    );
}

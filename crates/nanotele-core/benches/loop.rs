//! Benchmarks of the sampled loop (issue: foundation). Run: `cargo bench --bench loop`.
//!
//! - one 1 ms sample of the slave side in free motion (far field) and in contact, and in
//!   contact with each force law of `tip_sample.model`;
//! - the whole default 3 s run (3000 samples) on E = 10 GPa;
//! - the same contact sample and whole run with the long steps of issue 14
//!   (`sampling.long_substep_s = 100e-6`, the default since issue 14b) beside coarse sub-steps
//!   only (`sampling.long_substep_s = 0`), in the same run;
//! - the snap-in (five samples of a 15 nm/s staircase approach), the contact sample and the
//!   whole runs with the default tabulated fine steps of issue 14b beside the explicit fine
//!   steps of before (`sampling.fine_table_substep_s = 0`), in the same run;
//! - the whole default run warm (`default_run_3_s`: the stiffness tables' entries from the
//!   process-wide cache after the first run) and cold (`default_run_3_s_cold`: the cache emptied
//!   before each run, as the first run of a process); one table entry through the fixed-size
//!   exponential beside nalgebra's dynamic one (`discretisation_8x8`); the real-time engine's
//!   prefill from a cold cache (`slave_prefill_tables_cold`).

use nanotele_core::environment::{Environment, afm::AfmEnvironment};
use nanotele_core::physics::slave::SlaveSide;
use nanotele_core::scenario::Scenario;
use nanotele_core::sim::run_indentation;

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

/// A slave side pressed about 2 nm into the 10 GPa sample (a default-run state), with the
/// default long steps (`long`), coarse sub-steps only (`coarse`, `sampling.long_substep_s =
/// 0`), and each with the explicit fine steps of before issue 14b
/// (`sampling.fine_table_substep_s = 0`).
#[divan::bench(args = ["long", "coarse", "long-explicit-fine", "coarse-explicit-fine"])]
fn slave_sample_in_contact(bencher: divan::Bencher, integrator: &str) {
    let mut s = Scenario::default();
    s.sampling.long_substep_s = if integrator.starts_with("long") {
        nanotele_core::physics::slave::LONG_SUBSTEP_S
    } else {
        0.0
    };
    if integrator.ends_with("explicit-fine") {
        s.sampling.fine_table_substep_s = 0.0;
    }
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

/// One contact sample of the slave side with each force law (`tip_sample.model`), pressed
/// about 2 nm into the 10 GPa sample as above; DMT is measured in the same run for the
/// comparison (issue: each law within 2x DMT's cost).
#[divan::bench(args = ["dmt", "hertz", "jkr", "maugis-dugdale", "viscoelastic"])]
fn slave_sample_in_contact_by_model(bencher: divan::Bencher, model: &str) {
    use nanotele_core::scenario::ContactModel;
    let mut s = Scenario::default();
    s.tip_sample.model = ContactModel::ALL
        .into_iter()
        .find(|m| m.name() == model)
        .expect("a model name");
    let mut env = AfmEnvironment::new(&s);
    let x_target = 0.029;
    for k in 0..2000 {
        let x = x_target * (k as f64 / 1500.0).min(1.0);
        env.step(x, 0.0).unwrap();
    }
    assert!(env.penetration() > 1.5e-9, "{model}: {}", env.penetration());
    let u = s.scaling.position * x_target;
    bencher.bench_local(|| env.slave.advance(divan::black_box(u)).unwrap());
}

/// The five 1 ms samples around the snap-in of a 15 nm/s staircase approach from 9 nm (the
/// `convergence` example's command), from a copy of the side two samples before the first
/// contact, with explicit fine steps (`explicit`, `fine_table_substep_s = 0`, before issue
/// 14b) and the default tabulated fine steps of 250 ns (`tabulated`). The copies carry the
/// tables built on the way.
#[divan::bench(args = ["explicit", "tabulated"], sample_count = 30)]
fn slave_snap_in_5_samples(bencher: divan::Bencher, integrator: &str) {
    let mut s = Scenario::default();
    if integrator == "explicit" {
        s.sampling.fine_table_substep_s = 0.0;
    }
    let u = |k: usize| 9e-9 + 15e-9 * k as f64 * 1e-3;
    let mut sl = SlaveSide::from_scenario(&s);
    sl.settle(u(0));
    let a0 = sl.law_contact_separation();
    let mut before = vec![sl.clone()];
    let mut k = 0;
    while sl.separation() > a0 {
        sl.advance(u(k)).unwrap();
        k += 1;
        before.push(sl.clone());
        assert!(k < 1000, "no snap-in");
    }
    // k: the sample that ends in contact; start two samples before it
    let k0 = k - 3;
    let start = before.swap_remove(k0);
    bencher
        .with_inputs(|| start.clone())
        .bench_local_values(|mut sl: SlaveSide| {
            (k0..k0 + 5)
                .map(|j| sl.advance(divan::black_box(u(j))).unwrap().substeps)
                .sum::<u32>()
        });
}

/// The whole default run: 3 s of the indentation task at 1 kHz (since issue 14b: tabulated
/// fine steps and long steps in contact). Warm: from the second run of the process on, the
/// stiffness tables' entries come from the process-wide cache (as in a sweep or a benchmark
/// loop); `default_run_3_s_cold` is the first run of a process.
#[divan::bench(sample_count = 20)]
fn default_run_3_s() -> usize {
    run_indentation(&Scenario::default()).rows.len()
}

/// The whole default run from a cold start: the tables' cache emptied before each run (so it
/// builds its ~700 entries, as the first run of a process does).
#[divan::bench(sample_count = 20, sample_size = 1)]
fn default_run_3_s_cold(bencher: divan::Bencher) {
    bencher
        .with_inputs(nanotele_core::integrate::clear_table_cache)
        .bench_values(|()| run_indentation(&Scenario::default()).rows.len());
}

/// `SlaveSide::prefill_tables` from a cold cache (what the real-time engine does before its
/// loop: every entry over the law's stiffness range, about 5000 with the defaults).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn slave_prefill_tables_cold(bencher: divan::Bencher) {
    let s = Scenario::default();
    bencher
        .with_inputs(|| {
            nanotele_core::integrate::clear_table_cache();
            SlaveSide::from_scenario(&s)
        })
        .bench_local_values(|sl: SlaveSide| sl.prefill_tables());
}

/// One discretisation of the slave side (8 x 8 augmented exponential) over a tabulated fine
/// step (250 ns) with 100 N/m folded in: the fixed-size exponential (`fixed`, same bits) and
/// nalgebra's dynamic one (`dynamic`, before this), and the far-field step (1 ms, the most
/// squarings).
#[divan::bench(args = ["fixed-250ns", "dynamic-250ns", "fixed-1ms", "dynamic-1ms"])]
fn discretisation_8x8(bencher: divan::Bencher, path: &str) {
    use nanotele_core::integrate::Discretisation;
    let s = Scenario::default();
    let sl = SlaveSide::from_scenario(&s);
    let (a, b) = SlaveSide::<nanotele_core::physics::tip_sample::ContactLaw>::matrices(
        &sl.stage,
        &sl.cantilever,
    );
    let mut ag = a;
    for j in [0, 2] {
        for r in 0..4 {
            ag[(r, j)] -= 100.0 * b[(r, 1)];
        }
    }
    let h = if path.ends_with("1ms") { 1e-3 } else { 250e-9 };
    let fixed = path.starts_with("fixed");
    bencher.bench_local(|| {
        let ag = divan::black_box(&ag);
        if fixed {
            Discretisation::new(ag, &b, h)
        } else {
            Discretisation::new_dynamic(ag, &b, h)
        }
    });
}

/// The whole default run without long steps (`sampling.long_substep_s = 0`).
#[divan::bench(sample_count = 20)]
fn default_run_3_s_no_long_steps() -> usize {
    let mut s = Scenario::default();
    s.sampling.long_substep_s = 0.0;
    run_indentation(&s).rows.len()
}

/// The whole default run with the long steps and the explicit fine steps of before issue 14b
/// (`sampling.fine_table_substep_s = 0`; the opt-in long steps of issue 14).
#[divan::bench(sample_count = 20)]
fn default_run_3_s_explicit_fine() -> usize {
    let mut s = Scenario::default();
    s.sampling.fine_table_substep_s = 0.0;
    run_indentation(&s).rows.len()
}

/// The whole default run with the integrator before issue 14 (no long steps, explicit fine
/// steps): the baseline of issue 14's speed aims.
#[divan::bench(sample_count = 20)]
fn default_run_3_s_before_issue_14() -> usize {
    let mut s = Scenario::default();
    s.sampling.long_substep_s = 0.0;
    s.sampling.fine_table_substep_s = 0.0;
    run_indentation(&s).rows.len()
}

/// The whole default run with adaptive damping (the stability machinery on every sample).
#[divan::bench(sample_count = 20)]
fn default_run_3_s_adaptive() -> usize {
    let mut s = Scenario::default();
    s.damping.mode = nanotele_core::control::damping::DampingMode::Adaptive;
    run_indentation(&s).rows.len()
}

/// Miller's alpha and b* for one sample of `env` at (x, v), as the loop computes them.
fn alpha_and_damping<E: Environment>(bencher: divan::Bencher, env: &E, x: f64, v: f64) {
    use nanotele_core::control::damping::{DampingMode, LocalController};
    use nanotele_core::passivity::miller::{FiniteDifference, alpha};
    let c = LocalController {
        mode: DampingMode::Adaptive,
        fixed: 0.0,
        delta_available: 0.01,
        margin_fraction: 0.1,
        cap: 5.0,
    };
    let fd = FiniteDifference::default();
    bencher.bench_local(|| {
        let a = alpha(|x, v| env.probe(x, v), divan::black_box(x), v, 1e-3, &fd).unwrap();
        c.damping(a.alpha_n_s_per_m)
    });
}

/// Miller's alpha and b* for one sample on the AFM environment in contact.
#[divan::bench]
fn alpha_and_damping_afm_in_contact(bencher: divan::Bencher) {
    let s = Scenario::default();
    let mut env = AfmEnvironment::new(&s);
    for k in 0..2000 {
        env.step(0.029 * (k as f64 / 1500.0).min(1.0), 0.0).unwrap();
    }
    alpha_and_damping(bencher, &env, 0.029, 0.0);
}

/// Miller's alpha and b* for one sample on the linear wall.
#[divan::bench]
fn alpha_and_damping_wall(bencher: divan::Bencher) {
    let env = nanotele_core::environment::wall::WallEnvironment::new(&Scenario::default().wall);
    alpha_and_damping(bencher, &env, 0.02, 0.01);
}

/// One whole loop sample in contact (the contact state of `slave_sample_in_contact`), without
/// and with the identification of alpha on copies (`damping.identify_alpha`, issue 17): the
/// ratio of the two is the identification's cost.
#[divan::bench(args = [false, true])]
fn loop_sample_in_contact_identified(bencher: divan::Bencher, identify: bool) {
    use nanotele_core::sim::HapticLoop;
    let mut s = Scenario::default();
    s.damping.identify_alpha = identify;
    let mut lp = HapticLoop::new(&s, AfmEnvironment::new(&s));
    let x_target = 0.029;
    for k in 0..2000 {
        let x = x_target * (k as f64 / 1500.0).min(1.0);
        lp.sample(x).unwrap();
    }
    assert!(lp.env.penetration() > 1.5e-9);
    bencher.bench_local(|| {
        let out = lp.sample(divan::black_box(x_target)).unwrap();
        assert_eq!(out.identified.is_some(), identify);
        out.force
    });
}

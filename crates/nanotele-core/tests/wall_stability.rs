//! The sampled virtual wall, the classic case whose answer is known (Colgate & Schenkel 1997;
//! Miller et al. 2000; reading notes): a device of mass m and physical damping b pushed into a
//! wall of stiffness K and damping B (backward-difference velocity) at period T. Miller's alpha
//! is K T / 2 - B, and it is the exact stability boundary of b: with b 10 % below alpha the
//! contact oscillation grows, 10 % above it decays; adaptive damping makes every case decay.

use nanotele_core::scenario::Scenario;
use nanotele_core::sim::run;

/// The scenario: device (m, b), constant push F0, wall (K, B) at x_w = 0, period T, start at
/// rest 0.5 mm beyond the equilibrium F0 / K.
fn wall(m: f64, b: f64, k: f64, big_b: f64, t: f64, damping: &str) -> Scenario {
    let push = 10.0;
    let x_eq = push / k;
    Scenario::load(
        None,
        &[
            "environment.kind=wall".into(),
            format!("wall.stiffness_n_per_m={k}"),
            format!("wall.damping_n_s_per_m={big_b}"),
            "wall.position_m=0.0".into(),
            format!("device.mass_kg={m}"),
            format!("device.damping_n_s_per_m={b}"),
            "device.encoder_step_m=0.0".into(),
            format!("device.initial_position_m={}", x_eq + 0.5e-3),
            "operator.mass_kg=0.0".into(),
            "operator.damping_n_s_per_m=0.0".into(),
            "operator.stiffness_n_per_m=0.0".into(),
            format!("operator.push_n={push}"),
            "task.kind=hold".into(),
            "task.duration_s=12.0".into(),
            format!("sampling.rate_hz={}", 1.0 / t),
            format!("damping.mode={damping}"),
            "damping.max_n_s_per_m=100.0".into(),
            // the wall starts compressed: its stored energy (about 0.05 J) comes back out
            "stability.energy_bound_j=1.0".into(),
        ],
    )
    .expect("valid scenario")
}

/// Peak |x - x_eq| over the first and the last second of the run.
fn amplitudes(s: &Scenario) -> (f64, f64, f64) {
    let r = run(s).expect("runs");
    let x_eq = s.operator.push_n / s.wall.stiffness_n_per_m;
    let n = (1.0 / s.period_s()).round() as usize;
    let peak = |rows: &[nanotele_core::sim::Row]| {
        rows.iter()
            .map(|r| (r.master_position_m - x_eq).abs())
            .fold(0.0, f64::max)
    };
    let rows = &r.rows;
    assert!(
        rows.len() > 2 * n,
        "ran {} samples: {:?}",
        rows.len(),
        r.summary.failure
    );
    (
        peak(&rows[..n]),
        peak(&rows[rows.len() - n..]),
        r.summary.alpha_max,
    )
}

const CASES: [(f64, f64, f64); 6] = [
    // (K [N/m], T [s], B [N s/m])
    (1000.0, 1e-3, 0.0),
    (1000.0, 1e-3, 0.2),
    (1000.0, 1e-3, -0.2),
    (5000.0, 5e-4, 0.0),
    (5000.0, 5e-4, 0.5),
    (3000.0, 2e-3, -1.0),
];

#[test]
fn alpha_is_kt_over_2_minus_b_inside_the_wall() {
    for (k, t, big_b) in CASES {
        let expected = k * t / 2.0 - big_b;
        let (_, _, alpha_max) = amplitudes(&wall(0.1, 1.2 * expected, k, big_b, t, "none"));
        assert!(
            (alpha_max - expected).abs() < 1e-6 * expected.abs(),
            "K {k} T {t} B {big_b}: {alpha_max} vs {expected}"
        );
    }
}

#[test]
fn contact_grows_below_alpha_and_decays_above_it() {
    for (k, t, big_b) in CASES {
        let alpha = k * t / 2.0 - big_b;
        let m = 0.1;
        let (first, last, _) = amplitudes(&wall(m, 0.9 * alpha, k, big_b, t, "none"));
        assert!(
            last > 1.5 * first,
            "b = 0.9 alpha should grow: K {k} T {t} B {big_b}: {first:e} -> {last:e}"
        );
        let (first, last, _) = amplitudes(&wall(m, 1.1 * alpha, k, big_b, t, "none"));
        assert!(
            last < 0.7 * first,
            "b = 1.1 alpha should decay: K {k} T {t} B {big_b}: {first:e} -> {last:e}"
        );
    }
}

#[test]
fn adaptive_damping_makes_every_case_decay() {
    for (k, t, big_b) in CASES {
        let alpha = k * t / 2.0 - big_b;
        for b in [0.0, 0.5 * alpha, 0.9 * alpha] {
            let s = wall(0.1, b, k, big_b, t, "adaptive");
            let (first, last, _) = amplitudes(&s);
            assert!(
                last < 0.9 * first,
                "adaptive, b = {b}: K {k} T {t} B {big_b}: {first:e} -> {last:e}"
            );
            let st = run(&s).unwrap().summary;
            assert!(
                st.stable,
                "adaptive, b = {b}: K {k} T {t} B {big_b}: {:?}",
                st.verdict
            );
        }
    }
}

#[test]
fn colgate_bound_is_conservative_for_a_damped_wall() {
    // b > K T / 2 + |B| (passivity) against b > K T / 2 - B (stability): with B > 0 a device
    // damping between the two is stable though not passive by Colgate's bound.
    let (k, t, big_b) = (1000.0, 1e-3, 0.2);
    let b = 0.5 * ((k * t / 2.0 - big_b) + (k * t / 2.0 + big_b)); // 0.5 N s/m
    let (first, last, _) = amplitudes(&wall(0.1, b, k, big_b, t, "none"));
    assert!(last < 0.7 * first, "{first:e} -> {last:e}");
}

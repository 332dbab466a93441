//! The stability machinery on the AFM environment: alpha and b* over the paper's task on both
//! samples, and the documented setting where the loop without injected damping is unstable and
//! adaptive damping makes it stable (docs/model.md, "An unstable setting").

use nanotele_core::scenario::Scenario;
use nanotele_core::sim::run;

/// The paper's parameters with overrides.
fn scenario(extra: &[&str]) -> Scenario {
    let sets: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    Scenario::load(None, &sets).unwrap()
}

/// The documented unstable setting: a 250 Hz loop, a light fingertip grip (0.02 kg,
/// 0.5 N s/m) and twice the paper's force scaling.
const UNSTABLE: [&str; 4] = [
    "sampling.rate_hz=250",
    "operator.mass_kg=0.02",
    "operator.damping_n_s_per_m=0.5",
    "scaling.force=1.2e7",
];

#[test]
fn paper_task_alpha_and_damping_on_both_samples() {
    for e in ["1e9", "10e9"] {
        let set = format!("tip_sample.youngs_modulus_pa={e}");
        let r = run(&scenario(&[&set, "damping.mode=adaptive"])).unwrap();
        let sm = &r.summary;
        assert!(sm.stable, "E = {e}: {:?}", sm.verdict);
        // Miller's alpha in contact is sigma T / 2 with sigma the rendered stiffness: about
        // 150 N/m at the device on both samples (notes: eq. 7 brings them close), so ~0.075
        assert!(
            (0.05..0.1).contains(&sm.alpha_max),
            "E = {e}: alpha max {}",
            sm.alpha_max
        );
        // b* = 0 in free motion, non-zero in contact
        for row in r
            .rows
            .iter()
            .filter(|row| row.tip_surface_distance_m > 3e-9)
        {
            assert_eq!(row.injected_damping_n_s_per_m, 0.0);
        }
        assert!(r.rows.iter().any(|row| row.tip_surface_distance_m < 0.0 && row.injected_damping_n_s_per_m > 0.0));
        assert!(sm.dissipated_by_injection_j > 0.0);
        // port energies are recorded and the injection only dissipates
        let last = r.rows.last().unwrap();
        assert!(
            last.operator_port_energy_j.is_finite() && last.environment_port_energy_j.is_finite()
        );
    }
}

#[test]
fn unstable_without_damping_stable_with_adaptive_damping() {
    let none = run(&scenario(&UNSTABLE)).unwrap().summary;
    assert!(!none.stable, "{:?}", none.verdict);
    let adaptive = run(&scenario(
        &[UNSTABLE.as_slice(), &["damping.mode=adaptive"]].concat(),
    ))
    .unwrap()
    .summary;
    assert!(adaptive.stable, "{:?}", adaptive.verdict);
    assert!(adaptive.energy_generated_j < 0.5 * none.energy_generated_j);
    // Miller's condition explains it: alpha exceeds what device and hand dissipate
    let s = scenario(&UNSTABLE);
    let delta = s.device.damping_n_s_per_m + s.operator.damping_n_s_per_m;
    assert!(
        none.alpha_max > delta,
        "alpha {} vs delta {delta}",
        none.alpha_max
    );
}

/// A 10 Hz loop: 30 samples, Miller's alpha (7.75 N s/m) far above the 0.01 N s/m the device
/// dissipates. Not called stable, and the violated margin is flagged.
#[test]
fn a_10_hz_loop_is_not_called_stable_and_flags_the_violated_margin() {
    let sm = run(&scenario(&["sampling.rate_hz=10"])).unwrap().summary;
    assert_eq!(sm.samples, 30);
    assert!(!sm.stable, "{:?}", sm.verdict);
    assert_ne!(sm.verdict.outcome, nanotele_core::sim::Outcome::Stable);
    let m = sm.miller_margin;
    assert!(m.violated && m.violated_samples > 0);
    let min = m.min_n_s_per_m.unwrap();
    assert!((min - (0.01 - 7.7459)).abs() < 0.01, "margin {min}");
}

//! Passivity observer (Hannaford and Ryu 2002; paper section 3.6): for a passive
//! mass-spring-damper driven by a held random force, the energy observed into the port is at
//! least the energy stored at every sample.

// Inside a module named `passivity` so that `cargo test passivity` selects these tests.
mod passivity {

    use nanotele_core::passivity::PassivityError;
    use nanotele_core::passivity::energy::{
        PassivityObserver, cumulative_energy, cumulative_energy_held, energy_generated,
        input_output_product,
    };
    use proptest::prelude::*;

    /// Sampled run of `m x'' + b x' + k x = f` with `f` held over each sample of `dt`, from rest,
    /// integrated by RK4 with `sub` sub-steps. Returns positions and velocities at the `N + 1`
    /// sample instants.
    fn msd(m: f64, b: f64, k: f64, f: &[f64], dt: f64, sub: usize) -> (Vec<f64>, Vec<f64>) {
        let (mut x, mut v) = (0.0, 0.0);
        let (mut xs, mut vs) = (vec![x], vec![v]);
        let h = dt / sub as f64;
        let acc = |x: f64, v: f64, f: f64| (f - b * v - k * x) / m;
        for &fk in f {
            for _ in 0..sub {
                let (k1x, k1v) = (v, acc(x, v, fk));
                let (k2x, k2v) = (
                    v + h / 2.0 * k1v,
                    acc(x + h / 2.0 * k1x, v + h / 2.0 * k1v, fk),
                );
                let (k3x, k3v) = (
                    v + h / 2.0 * k2v,
                    acc(x + h / 2.0 * k2x, v + h / 2.0 * k2v, fk),
                );
                let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v, fk));
                x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
                v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            }
            xs.push(x);
            vs.push(v);
        }
        (xs, vs)
    }

    fn check_observer(m: f64, b: f64, k: f64, f: &[f64], dt: f64) {
        let (x, v) = msd(m, b, k, f, dt, 8);
        let stored: Vec<f64> = (1..x.len())
            .map(|i| 0.5 * m * v[i] * v[i] + 0.5 * k * x[i] * x[i])
            .collect();
        let scale = stored.iter().fold(1e-12_f64, |a, s| a.max(*s));
        // Exact (held-force) energy: E_k = W(k + 1) + dissipated, dissipated >= 0 and growing.
        let held = cumulative_energy_held(f, &x).unwrap();
        let mut last_dissipated = 0.0;
        for (i, (e, w)) in held.iter().zip(&stored).enumerate() {
            let dissipated = e - w;
            assert!(dissipated >= -1e-9 * scale, "sample {i}: E = {e} < W = {w}");
            assert!(
                dissipated >= last_dissipated - 1e-9 * scale,
                "sample {i}: dissipation decreased"
            );
            last_dissipated = dissipated;
        }
        assert!(energy_generated(&held).unwrap() <= 1e-9 * scale);
        // Sampled observer T sum f_j v_j: same up to the rectangle-rule error, bounded by
        // sum |f_j| |v_{j+1} - v_j| T (twice the first-order term).
        let rect = cumulative_energy(f, &v[..f.len()], dt).unwrap();
        let mut tol = 1e-9 * scale;
        for i in 0..f.len() {
            tol += f[i].abs() * (v[i + 1] - v[i]).abs() * dt;
            assert!(
                rect[i] >= stored[i] - tol,
                "sample {i}: T sum f v = {} < W = {} - {tol}",
                rect[i],
                stored[i]
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn observed_energy_bounds_stored_energy(
            m in 0.05f64..2.0,
            b in 0.0f64..5.0,
            k in 0.0f64..500.0,
            hold in 1usize..30,
            levels in prop::collection::vec(-2.0f64..2.0, 20..80),
        ) {
            let f: Vec<f64> = levels.iter().flat_map(|l| std::iter::repeat_n(*l, hold)).collect();
            check_observer(m, b, k, &f, 1e-3);
        }
    }

    #[test]
    fn observer_on_a_fixed_case_and_streaming_matches_batch() {
        let f: Vec<f64> = (0..3000).map(|i| ((i / 37) as f64 * 1.7).sin()).collect();
        check_observer(0.3, 0.8, 120.0, &f, 1e-3);
        let (_, v) = msd(0.3, 0.8, 120.0, &f, 1e-3, 8);
        let batch = cumulative_energy(&f, &v[..f.len()], 1e-3).unwrap();
        let mut obs = PassivityObserver::new(1e-3).unwrap();
        for (i, (fi, vi)) in f.iter().zip(&v).enumerate() {
            let e = obs.update(*fi, *vi).unwrap();
            assert!((e - batch[i]).abs() <= 1e-12 * batch[i].abs().max(1e-9));
        }
        assert_eq!(obs.samples(), f.len());
        assert!((obs.generated() - energy_generated(&batch).unwrap()).abs() < 1e-15);
    }

    #[test]
    fn active_port_generates_energy() {
        // A negative damper psi = -c v driven at velocity v: power into the port -c v^2 < 0.
        let c = 2.0;
        let dt = 1e-3;
        let v: Vec<f64> = (0..1000).map(|i| (i as f64 * dt * 6.0).sin()).collect();
        let psi: Vec<f64> = v.iter().map(|v| -c * v).collect();
        let e = cumulative_energy(&psi, &v, dt).unwrap();
        let want = c * v.iter().map(|v| v * v * dt).sum::<f64>();
        assert!((energy_generated(&e).unwrap() - want).abs() < 1e-12 * want);
    }

    #[test]
    fn energy_generated_and_product_by_hand() {
        assert_eq!(energy_generated(&[1.0, -2.0, 0.5]).unwrap(), 2.0);
        assert_eq!(energy_generated(&[0.0, 1.0, 3.0]).unwrap(), 0.0);
        assert_eq!(
            input_output_product(&[1.0, -2.0], &[3.0, 4.0]).unwrap(),
            vec![3.0, -8.0]
        );
        assert_eq!(
            cumulative_energy_held(&[2.0, -1.0], &[0.0, 0.5, 0.25]).unwrap(),
            vec![1.0, 1.25]
        );
    }

    #[test]
    fn bad_energy_inputs_give_their_errors() {
        assert_eq!(
            cumulative_energy(&[], &[], 1e-3),
            Err(PassivityError::MissingData { series: "force" })
        );
        assert!(matches!(
            cumulative_energy(&[1.0], &[1.0, 2.0], 1e-3),
            Err(PassivityError::LengthMismatch { .. })
        ));
        assert!(matches!(
            cumulative_energy(&[1.0], &[1.0], 0.0),
            Err(PassivityError::NonPositiveStep { .. })
        ));
        assert!(matches!(
            cumulative_energy(&[1.0, f64::INFINITY], &[1.0, 1.0], 1e-3),
            Err(PassivityError::NonFinite {
                what: "force",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            cumulative_energy_held(&[1.0, 2.0], &[0.0, 1.0]),
            Err(PassivityError::LengthMismatch {
                expected: "position = force + 1",
                ..
            })
        ));
        assert!(matches!(
            input_output_product(&[1.0], &[f64::NAN]),
            Err(PassivityError::NonFinite { what: "y", .. })
        ));
        assert_eq!(
            energy_generated(&[]),
            Err(PassivityError::MissingData { series: "energy" })
        );
        assert!(matches!(
            PassivityObserver::new(-1.0),
            Err(PassivityError::NonPositiveStep { .. })
        ));
        let mut obs = PassivityObserver::new(1e-3).unwrap();
        assert!(matches!(
            obs.update(f64::NAN, 1.0),
            Err(PassivityError::NonFinite { what: "f", .. })
        ));
        assert_eq!(obs.samples(), 0);
    }
}

//! Miller's lack of passivity `alpha` (eq. 12, 14, 15; notes) and the injected damping `b*`.

// Inside a module named `passivity` so that `cargo test passivity` selects these tests.
mod passivity {

    use nanotele_core::passivity::PassivityError;
    use nanotele_core::passivity::miller::{
        FiniteDifference, alpha, alpha_with_inertia, injected_damping,
    };

    /// Linear wall at `x_w`: `F = -K (x - x_w) - B v` inside (`x > x_w`), 0 outside.
    fn wall(k: f64, b: f64, x_w: f64) -> impl Fn(f64, f64) -> f64 {
        move |x, v| if x > x_w { -k * (x - x_w) - b * v } else { 0.0 }
    }

    #[test]
    fn linear_wall_alpha_is_kt_over_2_minus_b() {
        let fd = FiniteDifference::default();
        let mut checked = 0;
        for k in [-300.0_f64, 50.0, 2000.0, 1e5] {
            for t in [1e-4, 1e-3, 5e-3] {
                for b in [-3.0, -0.4, 0.2, 0.9, 5.0] {
                    let want = k * t / 2.0 - b;
                    if want.abs() < 0.1 {
                        continue; // a relative test needs alpha away from 0
                    }
                    for (x_w, x, v) in
                        [(0.01, 0.0123, 0.0), (0.01, 0.011, -0.05), (4.99, 5.0, 0.03)]
                    {
                        let a = alpha(wall(k, b, x_w), x, v, t, &fd).unwrap();
                        let err = (a.alpha_n_s_per_m - want).abs() / want.abs();
                        assert!(
                            err < 1e-9,
                            "K {k} T {t} B {b} x {x}: {} vs {want} ({err:e})",
                            a.alpha_n_s_per_m
                        );
                        assert!((a.sigma_n_per_m - k).abs() < 1e-6 * k.abs());
                        assert!((a.beta_n_s_per_m + b).abs() < 1e-8 * (b.abs() + 1.0));
                        assert_eq!(a.phi_kg, 0.0);
                        checked += 1;
                    }
                }
            }
        }
        assert!(checked > 100);
    }

    #[test]
    fn inertia_adds_two_phi_over_t() {
        let (k, b, mass, t) = (800.0, 0.3, 0.02, 1e-3);
        let env = move |x: f64, v: f64, a: f64| -mass * a - k * x - b * v;
        let r = alpha_with_inertia(env, 0.004, 0.01, 2.0, t, &FiniteDifference::default()).unwrap();
        let want = k * t / 2.0 - b + 2.0 * mass / t;
        assert!((r.alpha_n_s_per_m - want).abs() < 1e-9 * want, "{r:?}");
        assert!((r.phi_kg - mass).abs() < 1e-9 * mass);
    }

    #[test]
    fn spacing_is_max_of_absolute_and_relative() {
        let fd = FiniteDifference::default();
        let small = alpha(wall(100.0, 0.0, -1.0), 1e-3, 0.0, 1e-3, &fd).unwrap();
        assert!((small.dx_m - fd.dx_abs_m).abs() < 1e-12 * fd.dx_abs_m.max(1.0));
        assert!((small.dv_m_per_s - fd.dv_abs_m_per_s).abs() < 1e-15);
        let big = alpha(wall(100.0, 0.0, -1.0), 10.0, 0.0, 1e-3, &fd).unwrap();
        assert!((big.dx_m - 10.0 * fd.rel).abs() < 1e-9 * 10.0 * fd.rel);
    }

    /// Exact sampled loop of a mass `m` with device damping `b` on the wall `F_k = -K x_k - B v_k`
    /// (force held over each sample): stable iff both eigenvalues are inside the unit circle.
    fn mass_on_sampled_wall_is_stable(m: f64, b: f64, k: f64, bw: f64, t: f64) -> bool {
        let c = b * t / m;
        let z = -c;
        // phi1(z) = (e^z - 1) / z, phi2(z) = (e^z - 1 - z) / z^2, by series near 0.
        let (p1, p2) = if z.abs() < 1e-4 {
            (1.0 + z / 2.0 + z * z / 6.0, 0.5 + z / 6.0 + z * z / 24.0)
        } else {
            (z.exp_m1() / z, (z.exp_m1() - z) / (z * z))
        };
        let a = (-c).exp();
        let m00 = 1.0 - k * t * t * p2 / m;
        let m01 = t * p1 - bw * t * t * p2 / m;
        let m10 = -k * t * p1 / m;
        let m11 = a - bw * t * p1 / m;
        let (tr, det) = (m00 + m11, m00 * m11 - m01 * m10);
        det.abs() < 1.0 && tr.abs() < 1.0 + det // Jury test for a 2x2
    }

    #[test]
    fn alpha_is_the_stability_boundary_of_a_mass_on_a_sampled_wall() {
        // Notes: alpha = K T / 2 - B is the critical device damping (for both signs of B), while
        // Colgate and Schenkel's passivity bound K T / 2 + |B| is conservative when B > 0.
        let fd = FiniteDifference::default();
        for (m, k, bw, t) in [
            (0.1, 1000.0, 0.0, 1e-3),
            (0.1, 1000.0, 0.2, 1e-3),
            (0.1, 1000.0, -0.2, 1e-3),
            (0.5, 3000.0, 1.0, 1e-3),
            (1.0, 1e4, 3.0, 1e-3),
        ] {
            let (mut lo, mut hi) = (-100.0, 100.0);
            assert!(
                mass_on_sampled_wall_is_stable(m, hi, k, bw, t)
                    && !mass_on_sampled_wall_is_stable(m, lo, k, bw, t)
            );
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if mass_on_sampled_wall_is_stable(m, mid, k, bw, t) {
                    hi = mid
                } else {
                    lo = mid
                }
            }
            let a = alpha(wall(k, bw, 0.0), 0.01, 0.0, t, &fd)
                .unwrap()
                .alpha_n_s_per_m;
            let scale = k * t / 2.0 + bw.abs();
            assert!(
                (hi - a).abs() < 2e-3 * scale,
                "m {m} K {k} B {bw}: critical b {hi} vs alpha {a}"
            );
            if bw > 0.0 {
                assert!(k * t / 2.0 + bw.abs() > hi + 1.9 * bw);
            }
        }
    }

    #[test]
    fn injected_damping_rules() {
        // Deficit 0.3: margin added.
        assert!((injected_damping(1.0, 0.7, 0.05, 10.0).unwrap() - 0.35).abs() < 1e-15);
        // No deficit: zero, margin not added.
        assert_eq!(injected_damping(0.5, 0.7, 0.05, 10.0).unwrap(), 0.0);
        assert_eq!(injected_damping(0.7, 0.7, 0.05, 10.0).unwrap(), 0.0);
        // Cap binds.
        assert_eq!(injected_damping(50.0, 0.7, 0.05, 2.0).unwrap(), 2.0);
    }

    #[test]
    fn bad_miller_inputs_give_their_errors() {
        let fd = FiniteDifference::default();
        let w = wall(100.0, 0.0, 0.0);
        assert!(matches!(
            alpha(&w, f64::NAN, 0.0, 1e-3, &fd),
            Err(PassivityError::NonFinite { what: "x", .. })
        ));
        assert!(matches!(
            alpha(&w, 0.1, 0.0, 0.0, &fd),
            Err(PassivityError::NonPositiveStep { name: "dt", .. })
        ));
        let bad = FiniteDifference {
            dx_abs_m: 0.0,
            ..fd
        };
        assert!(matches!(
            alpha(&w, 0.1, 0.0, 1e-3, &bad),
            Err(PassivityError::InvalidParameter {
                name: "dx_abs_m",
                ..
            })
        ));
        let nan_env = |_: f64, _: f64| f64::NAN;
        assert!(matches!(
            alpha(nan_env, 0.1, 0.0, 1e-3, &fd),
            Err(PassivityError::NonFiniteForce { .. })
        ));
        assert!(matches!(
            injected_damping(f64::NAN, 0.0, 0.0, 1.0),
            Err(PassivityError::NonFinite { what: "alpha", .. })
        ));
        assert!(matches!(
            injected_damping(1.0, 0.0, -0.1, 1.0),
            Err(PassivityError::InvalidParameter { name: "margin", .. })
        ));
        assert!(matches!(
            injected_damping(1.0, 0.0, 0.0, -1.0),
            Err(PassivityError::InvalidParameter { name: "cap", .. })
        ));
    }
}

//! Frequency-domain passivity indices (notes on eq. 9 and 10) and the interconnection lemmas of
//! appendix II, against closed forms.

// Inside a module named `passivity` so that `cargo test passivity` selects these tests.
mod passivity {

    use nalgebra::Complex;
    use nanotele_core::passivity::PassivityError;
    use nanotele_core::passivity::lemmas::{
        feedback_index, operator_device_dissipation, parallel_index,
    };
    use nanotele_core::passivity::tf::{NyquistOptions, Stability, Tf};

    fn rel_err(got: f64, want: f64) -> f64 {
        (got - want).abs() / want.abs()
    }

    #[test]
    fn damper_is_isp_with_phi_equal_to_b() {
        for b in [0.01, 1.0, 37.0] {
            let g = Tf::damper(b).unwrap();
            let phi = g.isp_index().unwrap().value;
            assert!(rel_err(phi, b) < 0.01, "b = {b}: phi = {phi}");
            // A pure damper is also OSP with rho = 1 / b.
            let rho = g.osp_index().unwrap().value;
            assert!(rel_err(rho, 1.0 / b) < 0.01, "b = {b}: rho = {rho}");
        }
    }

    #[test]
    fn mass_damper_is_osp_with_rho_equal_to_b_and_not_isp() {
        for (m, b) in [(1.0, 2.0), (0.05, 0.3), (3.0, 100.0)] {
            let g = Tf::mass_damper(m, b).unwrap();
            let rho = g.osp_index().unwrap().value;
            assert!(rel_err(rho, b) < 0.01, "m = {m}, b = {b}: rho = {rho}");
            // Re G = b / (b^2 + m^2 w^2) -> 0: ISP index 0.
            let phi = g.isp_index().unwrap().value;
            assert!(phi.abs() < 1e-6 / b, "phi = {phi}");
        }
    }

    #[test]
    fn spring_is_passive_but_neither_isp_nor_osp() {
        let k = 250.0;
        let g = Tf::spring(k).unwrap();
        assert_eq!(g.stability().unwrap(), Stability::Marginal);
        let phi = g.isp_index().unwrap().value;
        let rho = g.osp_index().unwrap().value;
        assert!(phi.abs() < 1e-9 * k, "phi = {phi}");
        assert!(rho.abs() < 1e-9 / k, "rho = {rho}");
        assert!(g.is_passive(1e-12).unwrap());
    }

    /// `H_a(s) = a s / ((s + a)(s + 2 a))` has `max_w Re H_a = 1/3` at `w = sqrt(2) a`, away from
    /// every pole frequency (`a`, `2 a`). `1 - c H_a` has zeros `s^2 + (3 - c) a s + 2 a^2`, of
    /// magnitude `sqrt(2) a` when complex, so the tests take `c` with real zeros (`c < 0.17` or
    /// `c > 5.83`): then no inserted grid point sits on the extremum and the refinement is what
    /// is tested.
    fn h(a: f64) -> Tf {
        Tf::continuous(&[a, 0.0], &[1.0, 3.0 * a, 2.0 * a * a]).unwrap()
    }

    #[test]
    fn refined_isp_index_of_second_and_fourth_order_blocks() {
        for (a, c) in [(1.0, 0.1), (3.7, 8.0), (0.02, 6.0)] {
            // G = 1 - c H_a: min Re G = 1 - c / 3 at w = sqrt(2) a.
            let g = Tf::gain(1.0)
                .unwrap()
                .parallel(&h(a).series(&Tf::gain(-c).unwrap()).unwrap())
                .unwrap();
            let ix = g.isp_index().unwrap();
            let want = 1.0 - c / 3.0;
            // The grid alone (100 points a decade) is good to ~1e-4, the refinement to ~1e-12.
            assert!(
                rel_err(ix.value, want) < 1e-9,
                "a = {a}: {} vs {want}",
                ix.value
            );
            assert!(rel_err(ix.omega_rad_per_s, 2f64.sqrt() * a) < 1e-3);
            // A coarse grid of 3 points a decade still lands within 0.1 % after refinement.
            let coarse = NyquistOptions {
                points_per_decade: 3,
                ..Default::default()
            };
            let ix = g.isp_index_with(&coarse).unwrap();
            assert!(rel_err(ix.value, want) < 1e-3, "coarse: {}", ix.value);
        }
        // Fourth order: two dips four decades apart; the deeper one decides.
        let g = Tf::gain(1.0)
            .unwrap()
            .parallel(&h(1.0).series(&Tf::gain(-0.6).unwrap()).unwrap())
            .unwrap()
            .parallel(&h(1e4).series(&Tf::gain(-1.2).unwrap()).unwrap())
            .unwrap();
        assert_eq!(g.den().len(), 5);
        let ix = g.isp_index().unwrap();
        let want = 1.0 - 1.2 / 3.0; // the other dip's tail is < 1e-7 there
        assert!(rel_err(ix.value, want) < 1e-6, "{} vs {want}", ix.value);
    }

    #[test]
    fn refined_osp_index() {
        for c in [0.05, 0.15] {
            // 1/G = 1 - c H_1: min Re (1/G) = 1 - c/3 at w = sqrt(2); poles of G real.
            let g = Tf::continuous(&[1.0, 3.0, 2.0], &[1.0, 3.0 - c, 2.0]).unwrap();
            let ix = g.osp_index().unwrap();
            assert!(rel_err(ix.value, 1.0 - c / 3.0) < 1e-9, "{}", ix.value);
        }
    }

    #[test]
    fn discrete_indices_of_zoh_mass_damper() {
        // u_k -> v_k of a mass-damper under ZOH: G(z) = g / (z - a), a = exp(-b T / m),
        // g = (1 - a) / b. Re G(e^{j th}) = g (cos th - a) / (1 - 2 a cos th + a^2), minimum at
        // th = pi: -g / (1 + a). Re 1/G = (cos th - a) / g, minimum -(1 + a) / g. (The one-sample
        // delay makes the sampled map active at the Nyquist frequency.)
        let (m, b, t) = (0.5, 2.0, 1e-2);
        let g = Tf::mass_damper(m, b).unwrap().to_discrete_zoh(t).unwrap();
        let a = (-b * t / m).exp();
        let gg = (1.0 - a) / b;
        let isp = g.isp_index().unwrap();
        assert!(rel_err(isp.value, -gg / (1.0 + a)) < 1e-6, "{}", isp.value);
        assert!(rel_err(isp.omega_rad_per_s, std::f64::consts::PI / t) < 1e-12);
        let osp = g.osp_index().unwrap();
        assert!(rel_err(osp.value, -(1.0 + a) / gg) < 1e-6, "{}", osp.value);
    }

    #[test]
    fn zoh_matches_closed_forms() {
        let t = 0.01;
        let check = |cont: &Tf, want: &dyn Fn(Complex<f64>) -> Complex<f64>| {
            let d = cont.to_discrete_zoh(t).unwrap();
            for w in [0.3, 7.0, 150.0, 300.0] {
                let z = Complex::from_polar(1.0, w * t);
                let (got, exp) = (d.eval(z), want(z));
                assert!(
                    (got - exp).norm() < 1e-9 * exp.norm().max(1.0),
                    "w = {w}: {got} vs {exp}"
                );
            }
        };
        // 1 / (m s + b) -> g / (z - a).
        let (m, b) = (0.5, 2.0);
        let a = (-b * t / m).exp();
        check(&Tf::mass_damper(m, b).unwrap(), &|z| {
            Complex::new((1.0 - a) / b, 0.0) / (z - a)
        });
        // 1 / s^2 -> T^2 (z + 1) / (2 (z - 1)^2).
        check(&Tf::continuous(&[1.0], &[1.0, 0.0, 0.0]).unwrap(), &|z| {
            (z + 1.0) * (t * t / 2.0) / ((z - 1.0) * (z - 1.0))
        });
        // (s + 2) / (s + 1) = 1 + 1 / (s + 1) -> 1 + (1 - e^-T) / (z - e^-T).
        let e = (-t).exp();
        check(&Tf::continuous(&[1.0, 2.0], &[1.0, 1.0]).unwrap(), &|z| {
            Complex::new(1.0, 0.0) + (1.0 - e) / (z - e)
        });
        // Lightly damped oscillator 1 / (s^2 + 0.2 s + 100): compare with the modal formula.
        let (p1, p2) = (
            Complex::new(-0.1, (100.0f64 - 0.01).sqrt()),
            Complex::new(-0.1, -(100.0f64 - 0.01).sqrt()),
        );
        check(&Tf::continuous(&[1.0], &[1.0, 0.2, 100.0]).unwrap(), &|z| {
            // G(s)/s = 1/(100 s) + r1/(s - p1) + r2/(s - p2), r_i = 1 / (p_i (p_i - p_j)).
            let r1 = 1.0 / (p1 * (p1 - p2));
            let r2 = 1.0 / (p2 * (p2 - p1));
            let zm1 = z - 1.0;
            // (1 - 1/z) Z{G/s} = (z - 1)/z [ z/(100 (z - 1)) + r1 z/(z - e^{p1 T}) + ... ].
            Complex::new(0.01, 0.0)
                + zm1 * r1 / (z - (p1 * t).exp())
                + zm1 * r2 / (z - (p2 * t).exp())
        });
    }

    #[test]
    fn poles_and_stability() {
        let g = Tf::continuous(&[1.0], &[1.0, 3.0, 2.0]).unwrap();
        let mut p: Vec<f64> = g.poles().unwrap().iter().map(|c| c.re).collect();
        p.sort_by(f64::total_cmp);
        assert!((p[0] + 2.0).abs() < 1e-12 && (p[1] + 1.0).abs() < 1e-12);
        assert_eq!(g.stability().unwrap(), Stability::Stable);
        // Badly scaled cantilever-like poles: m s^2 + b s + k with m = 4.5e-11, k = 40.
        let (m, b, k) = (4.5e-11, 6.3e-8, 40.0);
        let c = Tf::continuous(&[1.0], &[m, b, k]).unwrap();
        for r in c.poles().unwrap() {
            let val = Complex::new(m, 0.0) * r * r + b * r + k;
            assert!(val.norm() < 1e-9 * k, "residual {val}");
        }
        assert_eq!(
            Tf::continuous(&[1.0], &[1.0, -1.0])
                .unwrap()
                .stability()
                .unwrap(),
            Stability::Unstable
        );
        assert_eq!(
            Tf::discrete(&[1.0], &[1.0, -0.5], 1e-3)
                .unwrap()
                .stability()
                .unwrap(),
            Stability::Stable
        );
        assert_eq!(
            Tf::discrete(&[1.0], &[1.0, -1.0], 1e-3)
                .unwrap()
                .stability()
                .unwrap(),
            Stability::Marginal
        );
        assert_eq!(
            Tf::discrete(&[1.0], &[1.0, -1.5], 1e-3)
                .unwrap()
                .stability()
                .unwrap(),
            Stability::Unstable
        );
    }

    #[test]
    fn unstable_block_is_refused_by_the_index() {
        let g = Tf::continuous(&[1.0], &[1.0, -2.0]).unwrap();
        match g.osp_index() {
            Err(PassivityError::UnstablePole { re, .. }) => assert!((re - 2.0).abs() < 1e-12),
            other => panic!("expected UnstablePole, got {other:?}"),
        }
        assert!(!g.is_passive(0.0).unwrap());
    }

    // ----- Lemmas (appendix II) -------------------------------------------------------------

    #[test]
    fn parallel_lemma_matches_nyquist_of_two_mass_dampers() {
        // Same force, velocities added. OSP of the sum >= b1 b2 / (b1 + b2), tight at w -> 0.
        for ((m1, b1), (m2, b2)) in [
            ((0.5, 2.0), (3.0, 1.0)),
            ((0.1, 0.4), (0.1, 0.4)),
            ((2.0, 9.0), (0.01, 0.5)),
        ] {
            let g = Tf::mass_damper(m1, b1)
                .unwrap()
                .parallel(&Tf::mass_damper(m2, b2).unwrap())
                .unwrap();
            let want = parallel_index(b1, b2).unwrap();
            assert!(rel_err(want, b1 * b2 / (b1 + b2)) < 1e-15);
            let got = g.osp_index().unwrap().value;
            assert!(rel_err(got, want) < 0.01, "{got} vs {want}");
        }
        // A negative index is allowed while the sum is positive: a damper b1 = 3 in parallel with
        // an active damper b2 = -1 (as admittances 1/b): 1/3 + (-1) = -2/3, OSP -3/2.
        let want = parallel_index(3.0, -1.0).unwrap();
        assert!(rel_err(want, -1.5) < 1e-15);
        let g = Tf::gain(1.0 / 3.0)
            .unwrap()
            .parallel(&Tf::gain(-1.0).unwrap())
            .unwrap();
        assert!(rel_err(g.osp_index().unwrap().value, want) < 0.01);
    }

    #[test]
    fn feedback_lemma_exact_for_osp_forward_and_isp_feedback() {
        // Mass-damper (OSP b1) with a damper b2 (ISP b2) in feedback: 1 / (m s + b1 + b2).
        for (m, b1, b2) in [(1.0, 2.0, 0.5), (0.2, 0.1, 4.0), (5.0, 3.0, -1.0)] {
            let g = Tf::mass_damper(m, b1)
                .unwrap()
                .feedback(&Tf::damper(b2).unwrap())
                .unwrap();
            let want = feedback_index(b1, b2).unwrap();
            let got = g.osp_index().unwrap().value;
            assert!(rel_err(got, want) < 0.01, "{got} vs {want}");
            let from_parts = Tf::mass_damper(m, b1).unwrap().osp_index().unwrap().value
                + Tf::damper(b2).unwrap().isp_index().unwrap().value;
            assert!(rel_err(from_parts, want) < 0.01);
        }
    }

    #[test]
    fn feedback_lemma_is_an_upper_bound_for_two_osp_blocks() {
        // Two mass-dampers in feedback: Re(1/G) = b1 + b2 / (b2^2 + m2^2 w^2) -> b1 as w -> inf,
        // so the loop is only b1-OSP although the lemma value is b1 + b2.
        let (m1, b1, m2, b2) = (1.0, 2.0, 0.5, 1.5);
        let g = Tf::mass_damper(m1, b1)
            .unwrap()
            .feedback(&Tf::mass_damper(m2, b2).unwrap())
            .unwrap();
        let got = g.osp_index().unwrap().value;
        assert!(rel_err(got, b1) < 0.01, "{got}");
        assert!(got < feedback_index(b1, b2).unwrap());
    }

    #[test]
    fn operator_device_dissipation_is_computed_from_the_tfs() {
        // Device 1 / (m s + b), arm (m_h s^2 + b_h s + k_h) / s: delta = b + b_h.
        for (m, b, mh, bh, kh) in [(0.2, 0.5, 1.0, 3.0, 200.0), (0.05, 2.0, 0.5, 0.0, 50.0)] {
            let d = operator_device_dissipation(
                &Tf::mass_damper(m, b).unwrap(),
                &Tf::mass_spring_damper_impedance(mh, bh, kh).unwrap(),
            )
            .unwrap();
            assert!(rel_err(d.delta, b + bh) < 0.01, "{d:?}");
            assert!(rel_err(d.lemma_value, b + bh) < 0.01, "{d:?}");
        }
    }

    #[test]
    fn lemma_preconditions() {
        assert_eq!(
            parallel_index(1.0, -1.0),
            Err(PassivityError::LemmaPrecondition { sum: 0.0 })
        );
        assert!(matches!(
            feedback_index(-2.0, 1.0),
            Err(PassivityError::LemmaPrecondition { .. })
        ));
    }

    #[test]
    fn bad_tf_inputs_give_their_errors() {
        assert_eq!(
            Tf::continuous(&[1.0], &[0.0, 0.0]),
            Err(PassivityError::ZeroDenominator)
        );
        assert_eq!(
            Tf::continuous(&[], &[1.0]),
            Err(PassivityError::EmptyPolynomial { which: "numerator" })
        );
        assert_eq!(
            Tf::continuous(&[1.0], &[]),
            Err(PassivityError::EmptyPolynomial {
                which: "denominator"
            })
        );
        assert!(matches!(
            Tf::continuous(&[1.0], &[1.0, f64::NAN]),
            Err(PassivityError::NonFinite {
                what: "denominator",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            Tf::discrete(&[1.0], &[1.0], 0.0),
            Err(PassivityError::NonPositiveStep { .. })
        ));
        assert!(matches!(
            Tf::mass_damper(0.0, 1.0),
            Err(PassivityError::InvalidParameter { name: "m", .. })
        ));
        let c = Tf::damper(1.0).unwrap();
        let d = Tf::discrete(&[1.0], &[1.0], 1e-3).unwrap();
        assert!(matches!(
            c.parallel(&d),
            Err(PassivityError::DomainMismatch { .. })
        ));
        assert!(matches!(
            Tf::discrete(&[1.0], &[1.0], 2e-3).unwrap().series(&d),
            Err(PassivityError::DomainMismatch { .. })
        ));
        assert!(matches!(
            Tf::mass_spring_damper_impedance(1.0, 1.0, 1.0)
                .unwrap()
                .to_discrete_zoh(1e-3),
            Err(PassivityError::Improper {
                num_degree: 2,
                den_degree: 1
            })
        ));
        assert!(matches!(
            d.to_discrete_zoh(1e-3),
            Err(PassivityError::DomainMismatch { .. })
        ));
        // Feedback that cancels exactly: 1 / (1 + 1 * (-1)).
        assert_eq!(
            Tf::gain(1.0).unwrap().feedback(&Tf::gain(-1.0).unwrap()),
            Err(PassivityError::ZeroDenominator)
        );
        // Absurdly scaled coefficients: an answer or an error, never a panic or a hang.
        let wild = Tf::continuous(&[1.0], &[1e-300, 1.0, 1e300]).unwrap();
        let _ = wild.isp_index();
        let _ = wild.osp_index();
        let _ = wild.to_discrete_zoh(1e-3);
        let bad = nanotele_core::passivity::tf::NyquistOptions {
            points_per_decade: 1,
            ..Default::default()
        };
        assert!(matches!(
            c.isp_index_with(&bad),
            Err(PassivityError::InvalidParameter { .. })
        ));
    }
}

//! Passivity indices from data (eq. 10) for linear blocks simulated inside the test (RK4 with
//! sub-steps, input held over each sample, output averaged over the sample so that
//! `sum u y dt` is the exact energy), against the closed-form indices.

// Inside a module named `passivity` so that `cargo test passivity` selects these tests.
mod passivity {

    use nanotele_core::passivity::PassivityError;
    use nanotele_core::passivity::data::{
        DataIndexOptions, isp_index_from_data, osp_index_from_data,
    };
    use nanotele_core::passivity::lemmas::parallel_index;

    /// Linear block `x' = A x + B u`, `y = C x + D u`.
    struct Lti {
        a: Vec<Vec<f64>>,
        b: Vec<f64>,
        c: Vec<f64>,
        d: f64,
    }

    impl Lti {
        /// Mean output over each sample for an input held over each sample, from rest.
        fn simulate(&self, u: &[f64], dt: f64, substeps: usize) -> Vec<f64> {
            let n = self.b.len();
            let mut x = vec![0.0; n];
            let h = dt / substeps as f64;
            // Augmented right-hand side: (x', q') with q = integral of y.
            let rhs = |x: &[f64], u: f64| -> (Vec<f64>, f64) {
                let dx = (0..n)
                    .map(|i| (0..n).map(|j| self.a[i][j] * x[j]).sum::<f64>() + self.b[i] * u)
                    .collect();
                let y = (0..n).map(|j| self.c[j] * x[j]).sum::<f64>() + self.d * u;
                (dx, y)
            };
            let axpy = |x: &[f64], k: &[f64], s: f64| -> Vec<f64> {
                x.iter().zip(k).map(|(a, b)| a + s * b).collect()
            };
            u.iter()
                .map(|&uk| {
                    let mut q = 0.0;
                    for _ in 0..substeps {
                        let (k1, y1) = rhs(&x, uk);
                        let (k2, y2) = rhs(&axpy(&x, &k1, h / 2.0), uk);
                        let (k3, y3) = rhs(&axpy(&x, &k2, h / 2.0), uk);
                        let (k4, y4) = rhs(&axpy(&x, &k3, h), uk);
                        for i in 0..n {
                            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                        }
                        q += h / 6.0 * (y1 + 2.0 * y2 + 2.0 * y3 + y4);
                    }
                    q / dt
                })
                .collect()
        }
    }

    /// SplitMix64, for reproducible random inputs without a dependency.
    struct Rng(u64);

    impl Rng {
        fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
    }

    /// Random force in [-1, 1] N held for `hold` samples.
    fn random_input(n: usize, hold: usize, seed: u64) -> Vec<f64> {
        let mut rng = Rng(seed);
        let mut u = Vec::with_capacity(n);
        let mut level = 0.0;
        for k in 0..n {
            if k % hold == 0 {
                level = rng.uniform();
            }
            u.push(level);
        }
        u
    }

    const DT: f64 = 1e-3;

    fn rel_err(got: f64, want: f64) -> f64 {
        (got - want).abs() / want.abs()
    }

    #[test]
    fn damper_from_data_is_isp_b() {
        let b = 3.5;
        let u = random_input(10_000, 7, 1);
        let y: Vec<f64> = u.iter().map(|u| b * u).collect();
        let ix = isp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
        assert!(rel_err(ix.value, b) < 0.01, "{ix:?}");
        assert_eq!(ix.window, 0..10_000);
    }

    #[test]
    fn mass_damper_from_data_is_osp_b() {
        for (m, b, seed) in [(0.5, 2.0, 2), (0.1, 0.3, 3)] {
            let sys = Lti {
                a: vec![vec![-b / m]],
                b: vec![1.0 / m],
                c: vec![1.0],
                d: 0.0,
            };
            let u = random_input(200_000, 20, seed);
            let y = sys.simulate(&u, DT, 4);
            let ix = osp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
            // u y = d/dt (m y^2 / 2) + b y^2 >= b y^2, tight when the mass returns to rest.
            assert!(ix.value >= b * (1.0 - 1e-6), "{ix:?}");
            assert!(rel_err(ix.value, b) < 0.01, "{ix:?}");
        }
    }

    #[test]
    fn spring_from_data_is_neither_isp_nor_osp() {
        // Velocity input: a multi-sine whose position returns to 0 at every multiple of 2 s.
        let k = 400.0;
        let sys = Lti {
            a: vec![vec![0.0]],
            b: vec![1.0],
            c: vec![k],
            d: 0.0,
        };
        let w = std::f64::consts::PI; // rad/s
        let u: Vec<f64> = (0..20_000)
            .map(|i| {
                let t = (i as f64 + 0.5) * DT;
                0.01 * ((w * t).sin() + 0.5 * (3.0 * w * t).cos())
            })
            .collect();
        let y = sys.simulate(&u, DT, 2);
        let phi = isp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
        let rho = osp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
        // 1 % of the spring's impedance |k / jw| (and of its inverse) at the excitation frequency.
        assert!(phi.value.abs() < 0.01 * k / w, "{phi:?}");
        assert!(rho.value.abs() < 0.01 * w / k, "{rho:?}");
        // A pure spring is lossless: never negative beyond rounding.
        assert!(phi.value > -1e-9 && rho.value > -1e-9);
    }

    #[test]
    fn parallel_mass_dampers_from_data_match_the_lemma() {
        // Equal time constants m_i / b_i: the velocities stay proportional, the worst split of
        // lemma 5 is realised at every instant and the data index is the lemma value.
        let (m1, b1, m2, b2) = (0.5, 2.0, 1.0, 4.0);
        let sys = Lti {
            a: vec![vec![-b1 / m1, 0.0], vec![0.0, -b2 / m2]],
            b: vec![1.0 / m1, 1.0 / m2],
            c: vec![1.0, 1.0],
            d: 0.0,
        };
        let u = random_input(200_000, 20, 4);
        let y = sys.simulate(&u, DT, 4);
        let want = parallel_index(b1, b2).unwrap();
        let ix = osp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
        assert!(rel_err(ix.value, want) < 0.01, "{ix:?} vs {want}");
        // Unequal time constants: the lemma is still a valid lower bound of the data index.
        let (m2, b2) = (3.0, 1.0);
        let sys = Lti {
            a: vec![vec![-b1 / m1, 0.0], vec![0.0, -b2 / m2]],
            b: vec![1.0 / m1, 1.0 / m2],
            c: vec![1.0, 1.0],
            d: 0.0,
        };
        let y = sys.simulate(&u, DT, 4);
        let ix = osp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
        assert!(
            ix.value >= parallel_index(b1, b2).unwrap() * (1.0 - 1e-6),
            "{ix:?}"
        );
    }

    #[test]
    fn feedback_from_data_matches_the_lemma() {
        // Mass-damper (OSP b1) with a damper b2 in the feedback path, simulated as a loop:
        // m v' = u - b2 v - b1 v. Lemma 6: OSP b1 + b2.
        let (m, b1, b2) = (0.4, 1.0, 2.5);
        let sys = Lti {
            a: vec![vec![(-b1 - b2) / m]],
            b: vec![1.0 / m],
            c: vec![1.0],
            d: 0.0,
        };
        let u = random_input(200_000, 20, 5);
        let y = sys.simulate(&u, DT, 4);
        let ix = osp_index_from_data(&u, &y, DT, &DataIndexOptions::default()).unwrap();
        assert!(rel_err(ix.value, b1 + b2) < 0.01, "{ix:?}");
    }

    #[test]
    fn closed_form_and_critical_sample_by_hand() {
        // A = [1, 2, 1, 2] dt, B = [1, 2, 3, 4] dt: bounds 1, 1, 1/3, 1/2 -> rho = 1/3 at k = 2.
        let u = [1.0, 1.0, 1.0, 1.0];
        let y = [1.0, 1.0, -1.0, 1.0];
        let ix = osp_index_from_data(&u, &y, 0.5, &DataIndexOptions::default()).unwrap();
        assert!((ix.value - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(ix.critical_sample, 2);
        // With W0 = 0.5 J: (A_k + W0) / B_k = (0.5+0.5)/0.5, (1+0.5)/1, (0.5+0.5)/1.5, (1+0.5)/2.
        let opts = DataIndexOptions {
            initial_storage_bound_j: 0.5,
            window: None,
        };
        let ix = osp_index_from_data(&u, &y, 0.5, &opts).unwrap();
        assert!((ix.value - 2.0 / 3.0).abs() < 1e-15);
        assert_eq!(ix.critical_sample, 2);
    }

    #[test]
    fn window_mid_record_needs_the_initial_storage_bound() {
        // A spring compressed in the first half gives its energy back in the second half.
        let k = 100.0;
        let sys = Lti {
            a: vec![vec![0.0]],
            b: vec![1.0],
            c: vec![k],
            d: 0.0,
        };
        let n = 4000;
        let u: Vec<f64> = (0..n)
            .map(|i| if i < n / 2 { 0.01 } else { -0.01 })
            .collect();
        let y = sys.simulate(&u, DT, 1);
        let x_mid = 0.01 * (n / 2) as f64 * DT;
        let stored = 0.5 * k * x_mid * x_mid;
        let window = Some(n / 2..n);
        let at_rest = isp_index_from_data(
            &u,
            &y,
            DT,
            &DataIndexOptions {
                initial_storage_bound_j: 0.0,
                window: window.clone(),
            },
        )
        .unwrap();
        assert!(at_rest.value < -1.0, "{at_rest:?}"); // looks active without its stored energy
        assert_eq!(at_rest.window, n / 2..n);
        let bounded = isp_index_from_data(
            &u,
            &y,
            DT,
            &DataIndexOptions {
                initial_storage_bound_j: stored,
                window,
            },
        )
        .unwrap();
        assert!(bounded.value > -1e-9 && bounded.value < 1e-6, "{bounded:?}");
    }

    #[test]
    fn bad_data_inputs_give_their_errors() {
        let o = DataIndexOptions::default();
        assert_eq!(
            osp_index_from_data(&[], &[], DT, &o),
            Err(PassivityError::MissingData { series: "u" })
        );
        assert_eq!(
            osp_index_from_data(&[1.0], &[1.0], DT, &o),
            Err(PassivityError::TooFewSamples { len: 1 })
        );
        assert!(matches!(
            osp_index_from_data(&[1.0, 2.0], &[1.0], DT, &o),
            Err(PassivityError::LengthMismatch {
                a_len: 2,
                b_len: 1,
                ..
            })
        ));
        assert!(matches!(
            isp_index_from_data(&[1.0, f64::NAN], &[1.0, 1.0], DT, &o),
            Err(PassivityError::NonFinite {
                what: "u",
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            isp_index_from_data(&[1.0, 1.0], &[1.0, 1.0], 0.0, &o),
            Err(PassivityError::NonPositiveStep { name: "dt", .. })
        ));
        assert!(matches!(
            isp_index_from_data(&[1.0, 1.0], &[1.0, 1.0], -1e-3, &o),
            Err(PassivityError::NonPositiveStep { .. })
        ));
        assert_eq!(
            osp_index_from_data(&[1.0, 1.0], &[0.0, 0.0], DT, &o),
            Err(PassivityError::ZeroSignal { series: "y" })
        );
        let w = DataIndexOptions {
            initial_storage_bound_j: 0.0,
            window: Some(1..5),
        };
        assert_eq!(
            osp_index_from_data(&[1.0; 3], &[1.0; 3], DT, &w),
            Err(PassivityError::BadWindow {
                start: 1,
                end: 5,
                len: 3
            })
        );
        let neg = DataIndexOptions {
            initial_storage_bound_j: -1.0,
            window: None,
        };
        assert!(matches!(
            osp_index_from_data(&[1.0; 3], &[1.0; 3], DT, &neg),
            Err(PassivityError::InvalidParameter {
                name: "initial_storage_bound_j",
                ..
            })
        ));
    }
}

//! The MLP surrogate: evaluation against an independent reference of the documented weight
//! layout, input gradient and parameter gradient against central finite differences,
//! normalisation (constant inputs, re-expression under wider ranges).

use nanotele_core::surrogate::lm::LeastSquares;
use nanotele_core::surrogate::mlp::{Layout, Mlp};
use nanotele_core::surrogate::norm::{MinMaxScaler, Normaliser};
use nanotele_core::surrogate::train::{MlpLeastSquares, Samples};

/// Physical ranges close to the application: position [m], velocity [m/s]; force [N].
fn norms(n_inputs: usize) -> (Normaliser, MinMaxScaler) {
    let ranges = [(0.0, 10e-9), (-50e-9, 50e-9), (-1.0, 3.0)];
    let cols = ranges[..n_inputs]
        .iter()
        .map(|&(a, b)| MinMaxScaler::from_range(a, b).expect("valid range"))
        .collect();
    (
        Normaliser::new(cols),
        MinMaxScaler::from_range(-30e-9, 20e-9).expect("valid range"),
    )
}

fn net(n_inputs: usize, hidden: &[usize], seed: u64) -> Mlp {
    let (i, o) = norms(n_inputs);
    Mlp::nguyen_widrow(Layout::new(n_inputs, hidden).expect("layout"), i, o, seed).expect("net")
}

/// Sample points inside (and a little outside) the ranges of `norms`.
fn points(n_inputs: usize) -> Vec<Vec<f64>> {
    let scale = [10e-9, 100e-9, 4.0];
    let offset = [0.0, -50e-9, -1.0];
    (0..25)
        .map(|k| {
            (0..n_inputs)
                .map(|i| {
                    offset[i] + scale[i] * (-0.1 + 1.2 * ((k * (7 + 3 * i)) % 25) as f64 / 24.0)
                })
                .collect()
        })
        .collect()
}

/// Reference forward pass written from the documented layout, with `f64::tanh`.
fn reference(m: &Mlp, x: &[f64]) -> f64 {
    let p = m.params();
    let mut a: Vec<f64> = x
        .iter()
        .zip(m.input_norm().columns())
        .map(|(&x, c)| {
            let r = c.range();
            if r.max > r.min {
                2.0 * (x - r.min) / (r.max - r.min) - 1.0
            } else {
                0.0
            }
        })
        .collect();
    let mut off = 0;
    let sizes = m.layout().layer_sizes();
    for l in 1..sizes.len() {
        let (fan_in, width) = (sizes[l - 1], sizes[l]);
        let mut next = vec![0.0; width];
        for (j, nj) in next.iter_mut().enumerate() {
            let mut s = p[off + width * fan_in + j];
            for (i, ai) in a.iter().enumerate() {
                s += p[off + i * width + j] * ai;
            }
            *nj = if l + 1 < sizes.len() { s.tanh() } else { s };
        }
        off += width * fan_in + width;
        a = next;
    }
    assert_eq!(off, p.len());
    let r = m.output_norm().range();
    r.min + (a[0] + 1.0) * (r.max - r.min) / 2.0
}

#[test]
fn eval_matches_an_independent_reference_of_the_layout() {
    for (n_in, hidden) in [
        (1, vec![10]),
        (2, vec![13]),
        (2, vec![6, 5]),
        (3, vec![4, 3, 2]),
    ] {
        let m = net(n_in, &hidden, 7);
        for x in points(n_in) {
            let (y, r) = (m.eval(&x), reference(&m, &x));
            assert!(
                (y - r).abs() < 1e-13 * 50e-9,
                "{n_in} {hidden:?} {x:?}: {y} vs {r}"
            );
            let (yg, _) = m.eval_with_input_gradient(&x);
            assert_eq!(y.to_bits(), yg.to_bits());
        }
    }
}

#[test]
fn input_gradient_matches_central_differences() {
    let widths = [10e-9, 100e-9, 4.0];
    for (n_in, hidden) in [(1, vec![10]), (2, vec![20]), (2, vec![6, 5]), (3, vec![7])] {
        let m = net(n_in, &hidden, 3);
        for x in points(n_in) {
            let (_, g) = m.eval_with_input_gradient(&x);
            assert_eq!(g.len(), n_in);
            for i in 0..n_in {
                let h = 1e-5 * widths[i];
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[i] += h;
                xm[i] -= h;
                let fd = (m.eval(&xp) - m.eval(&xm)) / (2.0 * h);
                // Force scale 50e-9 over input width: gradients are of order 50e-9 / width.
                let scale = 50e-9 / widths[i];
                assert!(
                    (g[i] - fd).abs() < 1e-6 * scale,
                    "{hidden:?} x={x:?} d/dx{i}: {} vs {fd}",
                    g[i]
                );
            }
        }
    }
}

#[test]
fn parameter_gradient_used_by_lm_matches_central_differences() {
    for (n_in, hidden) in [(1, vec![5]), (2, vec![8]), (2, vec![4, 3])] {
        let m = net(n_in, &hidden, 11);
        let pts = points(n_in);
        let targets: Vec<f64> = (0..pts.len()).map(|k| -20e-9 + 1e-9 * k as f64).collect();
        let samples = Samples::from_rows(&pts, &targets).expect("samples");
        let problem = MlpLeastSquares::new(&m, &samples).expect("problem");
        assert_eq!(problem.n_params(), m.params().len());
        let mut g = vec![0.0; problem.n_params()];
        for i in 0..problem.n_residuals() {
            let r = problem.residual_and_gradient(i, m.params(), &mut g);
            assert_eq!(r.to_bits(), problem.residual(i, m.params()).to_bits());
            for k in 0..g.len() {
                let h = 1e-6;
                let (mut pp, mut pm) = (m.params().to_vec(), m.params().to_vec());
                pp[k] += h;
                pm[k] -= h;
                let fd = (problem.residual(i, &pp) - problem.residual(i, &pm)) / (2.0 * h);
                assert!(
                    (g[k] - fd).abs() < 1e-7 * (1.0 + fd.abs()),
                    "{hidden:?} sample {i} param {k}: {} vs {fd}",
                    g[k]
                );
            }
        }
    }
}

#[test]
fn residual_is_normalised_output_minus_normalised_target() {
    let m = net(2, &[6], 5);
    let x = vec![vec![4e-9, 10e-9]];
    let t = [5e-9];
    let problem =
        MlpLeastSquares::new(&m, &Samples::from_rows(&x, &t).expect("samples")).expect("problem");
    let out = m.output_norm();
    let expected = out.forward(m.eval(&x[0])) - out.forward(t[0]);
    assert!((problem.residual(0, m.params()) - expected).abs() < 1e-14);
}

#[test]
fn constant_input_is_ignored() {
    let cols = vec![
        MinMaxScaler::from_range(0.0, 10e-9).expect("valid"),
        MinMaxScaler::from_range(2.0, 2.0).expect("valid"),
    ];
    let m = Mlp::nguyen_widrow(
        Layout::new(2, &[8]).expect("layout"),
        Normaliser::new(cols),
        MinMaxScaler::from_range(-1.0, 1.0).expect("valid"),
        9,
    )
    .expect("net");
    let (y0, g) = m.eval_with_input_gradient(&[3e-9, 2.0]);
    assert_eq!(y0, m.eval(&[3e-9, 17.0]));
    assert_eq!(g[1], 0.0);
    assert!(g[0].abs() > 0.0);
}

#[test]
fn renormalised_network_is_the_same_function() {
    for hidden in [vec![10], vec![5, 4]] {
        let m = net(2, &hidden, 21);
        let wider = Normaliser::new(vec![
            MinMaxScaler::from_range(-2e-9, 14e-9).expect("valid"),
            MinMaxScaler::from_range(-80e-9, 60e-9).expect("valid"),
        ]);
        let out = MinMaxScaler::from_range(-45e-9, 25e-9).expect("valid");
        let r = m.renormalised(wider.clone(), out).expect("same width");
        assert_eq!(r.input_norm(), &wider);
        for x in points(2) {
            let (a, b) = (m.eval(&x), r.eval(&x));
            assert!((a - b).abs() < 1e-12 * 50e-9, "{x:?}: {a} vs {b}");
        }
    }
}

#[test]
fn construction_rejects_inconsistent_parts() {
    let (i, o) = norms(2);
    let layout = Layout::new(2, &[3]).expect("layout");
    let n = layout.n_params();
    assert!(Mlp::new(layout.clone(), vec![0.0; n - 1], i.clone(), o).is_err());
    let mut p = vec![0.0; n];
    p[4] = f64::NAN;
    assert!(Mlp::new(layout.clone(), p, i, o).is_err());
    let (i1, _) = norms(1);
    assert!(Mlp::new(layout, vec![0.0; n], i1, o).is_err());
}

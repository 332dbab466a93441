//! Benchmarks of the neural surrogate (paper section 4.2.1): one evaluation of psi, one with
//! its input gradient (what the stability code of eq. 14-15 calls every sample), and the
//! training of both networks (position only; position and velocity) on a synthetic dataset
//! the size of the default one (30 runs x 3000 samples at 1 kHz).
//!
//! Run: `CARGO_BUILD_JOBS=1 nice -n 10 cargo bench --bench surrogate`.

use std::sync::LazyLock;

use divan::{Bencher, black_box};
use nanotele_core::surrogate::mlp::{Layout, Mlp};
use nanotele_core::surrogate::norm::{MinMaxScaler, Normaliser};
use nanotele_core::surrogate::train::{Samples, TrainOptions, train};

fn main() {
    divan::main();
}

/// Synthetic recording: 30 approach-retract runs of 3000 samples (1 kHz). Each run indents a
/// tanh-shaped wall at 5 nm to its own depth with its own number of strokes; the wall is met
/// 0.3 nm earlier on approach than on retraction (a hysteresis-like velocity dependence).
/// Returns (position, velocity, force) per sample, SI units.
fn recording() -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(90_000);
    for run in 0..30 {
        let depth = 5.5e-9 + 2.5e-9 * (run as f64 / 29.0);
        let strokes = 1 + run % 3;
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let w = std::f64::consts::PI * strokes as f64 / 3.0;
            let x = depth * (w * t).sin().powi(2);
            let v = depth * w * (2.0 * w * t).sin();
            out.push([x, v, wall(x, v)]);
        }
    }
    out
}

/// Force of the synthetic wall [N] at position `x` [m] and velocity `v` [m/s].
fn wall(x: f64, v: f64) -> f64 {
    let shift = 0.3e-9 * (v / 5e-9).tanh();
    30e-9 * 0.5 * (1.0 + ((x - 5e-9 + shift) / 0.5e-9).tanh()) - 2e-9
}

struct Data {
    train_1: Samples,
    val_1: Samples,
    train_2: Samples,
    val_2: Samples,
}

/// 24 runs for training (72 000 samples), 6 for validation (18 000).
static DATA: LazyLock<Data> = LazyLock::new(|| {
    let rec = recording();
    let split = |n_in: usize, val: bool| {
        let rows: Vec<&[f64; 3]> = rec
            .iter()
            .enumerate()
            .filter(|(i, _)| ((i / 3000) % 5 == 4) == val)
            .map(|(_, r)| r)
            .collect();
        let inputs = rows.iter().flat_map(|r| r[..n_in].to_vec()).collect();
        let targets = rows.iter().map(|r| r[2]).collect();
        Samples::new(n_in, inputs, targets).expect("finite synthetic data")
    };
    Data {
        train_1: split(1, false),
        val_1: split(1, true),
        train_2: split(2, false),
        val_2: split(2, true),
    }
});

fn net(n_inputs: usize, hidden: usize) -> Mlp {
    let ranges = vec![MinMaxScaler::from_range(0.0, 8e-9).expect("valid"); n_inputs];
    Mlp::nguyen_widrow(
        Layout::new(n_inputs, &[hidden]).expect("valid"),
        Normaliser::new(ranges),
        MinMaxScaler::from_range(-2e-9, 28e-9).expect("valid"),
        1,
    )
    .expect("valid")
}

#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_2_inputs(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| m.eval(black_box(&[4.9e-9, 1.0e-9])));
}

/// The same by the kernel before issue 14 (auto-vectorised), the baseline in the same run.
#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_2_inputs_baseline(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| m.eval_baseline(black_box(&[4.9e-9, 1.0e-9])));
}

/// One evaluation with the input gradient, 2 inputs; 0 hidden neurons is not a network, so
/// the smallest width (1) separates the fixed cost from the cost per neuron. Many calls per
/// sample: a single call is near the timer's precision.
#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_with_gradient_2_inputs(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| m.eval_with_input_gradient(black_box(&[4.9e-9, 1.0e-9])));
}

/// The same by the kernel before issue 14 (auto-vectorised), the baseline in the same run.
#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_with_gradient_2_inputs_baseline(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| m.eval_with_input_gradient_baseline(black_box(&[4.9e-9, 1.0e-9])));
}

/// The same by the AVX2 kernel over whole blocks of 8 neurons (before the 4-neuron registers),
/// the baseline in the same run on CPUs with AVX2 and without AVX-512F.
#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_with_gradient_2_inputs_blocks_baseline(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| m.eval_with_input_gradient_blocks(black_box(&[4.9e-9, 1.0e-9])));
}

/// The same without the gradient.
#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_2_inputs_blocks_baseline(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| m.eval_blocks(black_box(&[4.9e-9, 1.0e-9])));
}

/// PROTOTYPE, not the default: the same with a rational minimax `tanh` (max abs error 6.7e-16,
/// other bits), on CPUs with AVX2 and FMA; what a cheaper `tanh` would give.
#[divan::bench(args = [1, 10, 20], sample_size = 1000)]
fn eval_with_gradient_2_inputs_rational_tanh(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    if !m.has_rational_tanh_prototype() {
        return;
    }
    bencher.bench_local(|| m.eval_with_input_gradient_rational_tanh(black_box(&[4.9e-9, 1.0e-9])));
}

/// Miller's alpha of the position-velocity network as the loop used it before issue 17:
/// central differences over 10 um and 5 mm/s (four evaluations); the baseline of the next.
#[divan::bench(args = [10, 20], sample_size = 1000)]
fn alpha_finite_differences_2_inputs(bencher: Bencher, hidden: usize) {
    use nanotele_core::passivity::miller::{FiniteDifference, alpha};
    let m = net(2, hidden);
    let fd = FiniteDifference {
        dx_abs_m: 1e-5,
        dv_abs_m_per_s: 5e-3,
        ..FiniteDifference::default()
    };
    bencher.bench_local(|| {
        alpha(
            |x, v| m.eval(&[x, v]),
            black_box(4.9e-9),
            black_box(1.0e-2),
            1e-3,
            &fd,
        )
        .expect("finite")
        .alpha_n_s_per_m
    });
}

/// The same alpha from the analytic input gradient (one evaluation with its gradient).
#[divan::bench(args = [10, 20], sample_size = 1000)]
fn alpha_analytic_2_inputs(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| {
        let (_, g) = m.eval_with_input_gradient(black_box(&[4.9e-9, 1.0e-2]));
        -g[0] * 1e-3 / 2.0 + g[1]
    });
}

/// Alpha near rest as `NeuralEnvironment::alpha_analytic` takes it for |v| < 5 mm/s: the
/// gradient on both branches (v = +-5 mm/s), the larger alpha kept: two evaluations (one pass
/// over both points measured the same, so the evaluation is bound by its operations, not by
/// their latency).
#[divan::bench(args = [10, 20], sample_size = 1000)]
fn alpha_analytic_near_rest_2_inputs(bencher: Bencher, hidden: usize) {
    let m = net(2, hidden);
    bencher.bench_local(|| {
        let x = black_box(4.9e-9);
        let (_, up) = m.eval_with_input_gradient(&[x, 5e-3]);
        let (_, down) = m.eval_with_input_gradient(&[x, -5e-3]);
        (-up[0] * 1e-3 / 2.0 + up[1]).max(-down[0] * 1e-3 / 2.0 + down[1])
    });
}

#[divan::bench(args = [10, 20])]
fn eval_1_input(bencher: Bencher, hidden: usize) {
    let m = net(1, hidden);
    bencher.bench_local(|| m.eval(black_box(&[4.9e-9])));
}

/// Both networks with the default options (10 hidden neurons, 3 restarts, trainlm defaults).
#[divan::bench(sample_count = 3, sample_size = 1)]
fn train_both_networks(bencher: Bencher) {
    let d = &*DATA;
    let options = TrainOptions::default();
    bencher.bench(|| {
        let one = train(&d.train_1, Some(&d.val_1), None, &options, |_| {}).expect("trains");
        let two = train(&d.train_2, Some(&d.val_2), None, &options, |_| {}).expect("trains");
        (one.report.epochs, two.report.epochs)
    });
}

/// The machine's peak: 12 independent chains of 8-lane fused multiply-adds in registers,
/// 1000 rounds = 192 000 flop per call (divide by the median for FLOP/s).
#[divan::bench]
fn peak_fma_192k_flop() -> f64 {
    nanotele_core::surrogate::gram::peak_fma(black_box(1000))
}

/// The trainer's Gram kernel on one block of the position network's `[J r]^T` (32 rows of
/// 128 samples, the rows on 64-byte boundaries as the trainer keeps them): 36 tiles of 4 x 4
/// entries x 128 samples x 2 = 147 456 flop per call.
#[divan::bench]
fn gram_block_32x128(bencher: Bencher) {
    gram_block(bencher, nanotele_core::surrogate::gram::gram_lower);
}

/// The same by the AVX2 kernel before the half tiles (`tiles::<1, _>`), the baseline in the
/// same run.
#[divan::bench]
fn gram_block_32x128_baseline(bencher: Bencher) {
    gram_block(bencher, nanotele_core::surrogate::gram::gram_lower_baseline);
}

type GramFn = fn(&[f64], usize, usize, usize, &mut [[f64; nanotele_core::surrogate::gram::LANES]]);

fn gram_block(bencher: Bencher, gram_lower: GramFn) {
    use nanotele_core::surrogate::gram::LANES;
    let (rows, ld) = (32, 128);
    let raw: Vec<f64> = (0..rows * ld + 8)
        .map(|k| ((k * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let off = raw.as_ptr().align_offset(64).min(7);
    let a = &raw[off..off + rows * ld];
    let mut c = vec![[0.0; LANES]; rows * rows];
    bencher.bench_local(|| gram_lower(black_box(a), rows, ld, ld, &mut c));
}

/// The trainer's problem of the position network on the synthetic training set (72 000
/// samples), at Nguyen-Widrow parameters.
fn problem_1() -> (nanotele_core::surrogate::train::MlpLeastSquares, Vec<f64>) {
    let d = &*DATA;
    let m = net(1, 10);
    let p = nanotele_core::surrogate::train::MlpLeastSquares::new(&m, &d.train_1).expect("fits");
    (p, m.params().to_vec())
}

/// The forward pass of one trial step (residuals, hidden activations kept) over one chunk of
/// 2048 rows of the position network: 20 480 sample-neurons per call.
#[divan::bench]
fn trial_forward_2048_rows(bencher: Bencher) {
    use nanotele_core::surrogate::lm::LeastSquares;
    let (p, params) = problem_1();
    let mut out = vec![0.0; 128];
    let mut kept = vec![0.0; p.kept_len(128)];
    bencher.bench_local(|| {
        for b in (0..2048).step_by(128) {
            p.residuals_keeping(b..b + 128, black_box(&params), &mut out, &mut kept);
        }
    });
}

/// The forward pass alone (`mlp::forward_rows`, activations kept) over 2048 rows of the
/// position network in blocks of 128, as in the trial step: 20 480 sample-neurons per call.
fn forward_rows_2048(bencher: Bencher, baseline: bool) {
    let d = &*DATA;
    let m = net(1, 10);
    let inputs: Vec<f64> = d.train_1.inputs()[..2048]
        .iter()
        .map(|x| x / 8e-9 * 2.0 - 1.0)
        .collect();
    let mut out = vec![0.0; 128];
    let mut kept = vec![0.0; 10 * 128];
    bencher.bench_local(|| {
        for b in (0..2048).step_by(128) {
            nanotele_core::surrogate::mlp::forward_rows_for_bench(
                m.layout(),
                black_box(m.params()),
                &inputs[b..b + 128],
                &mut out,
                Some(&mut kept),
                baseline,
            );
        }
    });
}

#[divan::bench]
fn forward_rows_2048_rows(bencher: Bencher) {
    forward_rows_2048(bencher, false);
}

/// The same by the auto-vectorised kernel it replaced on AVX2, the baseline in the same run.
#[divan::bench]
fn forward_rows_2048_rows_baseline(bencher: Bencher) {
    forward_rows_2048(bencher, true);
}

/// Ten epochs of `trainlm` past its start (on the default dataset every epoch of every run is a
/// refused trial, then one taken with its Gram matrix formed in the same pass, then the
/// validation pass; docs/model.md, Training and evaluation): the position network on
/// the synthetic training set with its validation set, default options, from the parameters
/// reached after 60 epochs. Divide by 10 for one epoch (about 2 trial passes over 72 000
/// samples, one Gram matrix, one validation pass over 18 000).
#[divan::bench(sample_count = 10, sample_size = 1)]
fn lm_10_epochs_position(bencher: Bencher) {
    use nanotele_core::surrogate::lm::{LeastSquares, LmOptions, minimize};
    let d = &*DATA;
    let (p, params) = problem_1();
    let m = net(1, 10);
    let val = nanotele_core::surrogate::train::MlpLeastSquares::new(&m, &d.val_1).expect("fits");
    let warm = LmOptions {
        max_epochs: 60,
        ..LmOptions::default()
    };
    let start = minimize(&p, None, &params, &warm, |_| {}).expect("trains");
    let options = LmOptions {
        max_epochs: 10,
        mu: start.history.last().expect("epochs").mu,
        ..LmOptions::default()
    };
    bencher.bench_local(|| {
        let r = minimize(
            &p,
            Some(&val as &dyn LeastSquares),
            &start.params,
            &options,
            |_| {},
        )
        .expect("trains");
        assert_eq!(r.epochs, 10);
        r.train_mse
    });
}

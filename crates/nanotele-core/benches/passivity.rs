//! Benchmarks of the passivity toolkit: Miller's alpha (eq. 15) for one sample on a wall
//! closure, and the frequency-domain OSP/ISP index of a fourth-order transfer function.

use nanotele_core::passivity::miller::{FiniteDifference, alpha};
use nanotele_core::passivity::tf::Tf;

fn main() {
    divan::main();
}

/// One sample of the adaptive-damping block: alpha of a linear wall at 1 kHz.
#[divan::bench]
fn alpha_one_sample_on_a_wall() -> f64 {
    let (k, b, x_w) = (180.0, 0.05, 0.01);
    let wall = move |x: f64, v: f64| if x > x_w { -k * (x - x_w) - b * v } else { 0.0 };
    let fd = FiniteDifference::default();
    alpha(
        wall,
        divan::black_box(0.0123),
        divan::black_box(-0.02),
        1e-3,
        &fd,
    )
    .map(|a| a.alpha_n_s_per_m)
    .unwrap_or(f64::NAN)
}

/// Fourth order: 1 - 0.6 H_1 - 1.2 H_1e4 with H_a = a s / ((s + a)(s + 2 a)).
fn fourth_order() -> Option<Tf> {
    let h = |a: f64, c: f64| Tf::continuous(&[-c * a, 0.0], &[1.0, 3.0 * a, 2.0 * a * a]).ok();
    Tf::gain(1.0)
        .ok()?
        .parallel(&h(1.0, 0.6)?)
        .ok()?
        .parallel(&h(1e4, 1.2)?)
        .ok()
}

#[divan::bench]
fn isp_index_fourth_order(bencher: divan::Bencher) {
    let g = fourth_order();
    bencher.bench(|| {
        divan::black_box(&g)
            .as_ref()
            .and_then(|g| g.isp_index().ok())
            .map(|ix| ix.value)
    });
}

#[divan::bench]
fn osp_index_fourth_order(bencher: divan::Bencher) {
    let g = fourth_order();
    bencher.bench(|| {
        divan::black_box(&g)
            .as_ref()
            .and_then(|g| g.osp_index().ok())
            .map(|ix| ix.value)
    });
}

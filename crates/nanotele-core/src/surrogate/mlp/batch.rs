//! The trainer's kernels for a network with one hidden layer, sample-major: eight samples at
//! a time in the lanes of a vector (where the evaluation kernels of `kernels` go across the
//! neurons of one sample), so that no lane is wasted on padding neurons.
//!
//! [`forward_rows`] gives the normalised outputs of a block of rows and can keep the hidden
//! activations; [`jacobian_t_rows`] forms the transposed Jacobian (one row per parameter,
//! the samples along it, as the Gram kernel of the trainer wants it) from the kept
//! activations, without a second `tansig`. Both do the operations of `kernels::packed_pass` in
//! its order (the same pre-activation sums, the output summed in [`LANES`] partial sums by
//! neuron index modulo [`LANES`], added pairwise), so outputs and Jacobian entries are the same
//! bits as the evaluation paths (test in `mlp::tests`). No FMA, as in `kernels`.
//!
//! On a CPU with AVX2 and without AVX-512F, [`forward_rows`] runs the kernel in AVX2
//! intrinsics of `kernels` (two neurons of a group at a time, the same operations in the same
//! order, test `forward_rows_equal_portable_bitwise`); on AVX-512F, and as the benchmarks'
//! baseline, the auto-vectorised [`forward_rows_baseline`].

use multiversion::multiversion;

use super::MAX_INPUTS;
use super::kernels::tansig;
use super::layout::{LANES, Layout};

/// Samples per vector of the sample-major kernels.
pub(crate) const GROUP: usize = 8;

/// Rows of a block rounded up to whole groups: the stride of the kept activations and the
/// columns a Jacobian block needs.
pub(crate) fn padded(rows: usize) -> usize {
    rows.div_ceil(GROUP) * GROUP
}

/// Normalised outputs of a one-hidden-layer network for the rows of `inputs` (row-major,
/// normalised), into `out`; with `keep`, also the hidden activations, neuron `j` of row `s` at
/// `keep[j * padded(rows) + s]`. On a CPU with AVX2 and without AVX-512F, the kernel in AVX2
/// intrinsics (`kernels::forward_rows_avx2`), else [`forward_rows_baseline`]; the same bits.
pub(crate) fn forward_rows(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    #[allow(unused_mut)] mut keep: Option<&mut [f64]>,
) {
    #[cfg(target_arch = "x86_64")]
    if !std::is_x86_feature_detected!("avx512f")
        && super::kernels::forward_rows_avx2(layout, params, inputs, out, keep.as_deref_mut())
    {
        return;
    }
    forward_rows_baseline(layout, params, inputs, out, keep);
}

/// [`forward_rows`] auto-vectorised, built for AVX-512F or AVX2 when the CPU has it: the path
/// on AVX-512F, and the path before the AVX2 kernel (the benchmarks' baseline).
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
pub(crate) fn forward_rows_baseline(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    keep: Option<&mut [f64]>,
) {
    // the default width (10) compiled with its loops unrolled, the partial sums in registers
    match (layout.n_inputs, layout.hidden[0]) {
        (1, 10) => forward_n::<1, 10>(layout, params, inputs, out, keep),
        (2, 10) => forward_n::<2, 10>(layout, params, inputs, out, keep),
        (1, _) => forward_n::<1, 0>(layout, params, inputs, out, keep),
        (2, _) => forward_n::<2, 0>(layout, params, inputs, out, keep),
        _ => forward_n::<MAX_INPUTS, 0>(layout, params, inputs, out, keep),
    }
}

#[inline(always)]
fn reduce(acc: &[[f64; GROUP]; LANES], l: usize) -> f64 {
    ((acc[0][l] + acc[1][l]) + (acc[2][l] + acc[3][l]))
        + ((acc[4][l] + acc[5][l]) + (acc[6][l] + acc[7][l]))
}

/// Inputs of group `g` (rows `g * GROUP ..`), input-major; rows past the end are 0.
#[inline(always)]
fn gather<const N: usize>(inputs: &[f64], n: usize, rows: usize, g: usize) -> [[f64; GROUP]; N] {
    let mut u = [[0.0; GROUP]; N];
    for l in 0..GROUP.min(rows - g * GROUP) {
        let row = &inputs[(g * GROUP + l) * n..(g * GROUP + l + 1) * n];
        for (ui, &x) in u.iter_mut().zip(row) {
            ui[l] = x;
        }
    }
    u
}

/// `N` inputs at most; `H` hidden neurons if not 0 (then the loops have constant bounds),
/// else the layout's.
#[inline(always)]
fn forward_n<const N: usize, const H: usize>(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    out: &mut [f64],
    mut keep: Option<&mut [f64]>,
) {
    let n = layout.n_inputs;
    let h = if H > 0 { H } else { layout.hidden[0] };
    let rows = out.len();
    let ld = padded(rows);
    let (w_in, rest) = params.split_at(n * h);
    let (bias, rest) = rest.split_at(h);
    let (w_out, b_out) = rest.split_at(h);
    let b_out = b_out[0];
    for g in 0..rows.div_ceil(GROUP) {
        let u = gather::<N>(inputs, n, rows, g);
        let mut acc = [[0.0; GROUP]; LANES];
        for j in 0..h {
            let mut z = [bias[j]; GROUP];
            for (i, ui) in u[..n].iter().enumerate() {
                let w = w_in[i * h + j];
                for l in 0..GROUP {
                    z[l] += w * ui[l];
                }
            }
            let mut a = [0.0; GROUP];
            for l in 0..GROUP {
                a[l] = tansig(z[l]);
            }
            let acc_j = &mut acc[j % LANES];
            for l in 0..GROUP {
                acc_j[l] += w_out[j] * a[l];
            }
            if let Some(k) = keep.as_deref_mut() {
                k[j * ld + g * GROUP..j * ld + (g + 1) * GROUP].copy_from_slice(&a);
            }
        }
        // all lanes at once (vector adds), then the rows that exist
        let mut y = [0.0; GROUP];
        for (l, y) in y.iter_mut().enumerate() {
            *y = b_out + reduce(&acc, l);
        }
        let s0 = g * GROUP;
        let end = (s0 + GROUP).min(rows);
        out[s0..end].copy_from_slice(&y[..end - s0]);
    }
}

/// The transposed Jacobian of the normalised output for the rows of `inputs`, from the
/// activations `kept` by [`forward_rows`] at the same `params`: d out_s / d p_k at
/// `jt[k * ld + s]` for `s < rows`, and 0 for `rows <= s < padded(rows)` (`ld >= padded(rows)`).
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
pub(crate) fn jacobian_t_rows(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    rows: usize,
    kept: &[f64],
    jt: &mut [f64],
    ld: usize,
) {
    match (layout.n_inputs, layout.hidden[0]) {
        (1, 10) => jacobian_n::<1, 10>(layout, params, inputs, rows, kept, jt, ld),
        (2, 10) => jacobian_n::<2, 10>(layout, params, inputs, rows, kept, jt, ld),
        (1, _) => jacobian_n::<1, 0>(layout, params, inputs, rows, kept, jt, ld),
        (2, _) => jacobian_n::<2, 0>(layout, params, inputs, rows, kept, jt, ld),
        _ => jacobian_n::<MAX_INPUTS, 0>(layout, params, inputs, rows, kept, jt, ld),
    }
}

#[inline(always)]
fn jacobian_n<const N: usize, const H: usize>(
    layout: &Layout,
    params: &[f64],
    inputs: &[f64],
    rows: usize,
    kept: &[f64],
    jt: &mut [f64],
    ld: usize,
) {
    let n = layout.n_inputs;
    let h = if H > 0 { H } else { layout.hidden[0] };
    let ldk = padded(rows);
    let w_out = &params[n * h + h..n * h + 2 * h];
    for g in 0..rows.div_ceil(GROUP) {
        let u = gather::<N>(inputs, n, rows, g);
        let s0 = g * GROUP;
        // lanes past the last row get 0 in every column
        let mut live = [0.0; GROUP];
        for x in live.iter_mut().take(rows - s0) {
            *x = 1.0;
        }
        for j in 0..h {
            let mut a = [0.0; GROUP];
            a.copy_from_slice(&kept[j * ldk + s0..j * ldk + s0 + GROUP]);
            let mut d = [0.0; GROUP];
            for l in 0..GROUP {
                d[l] = w_out[j] * (1.0 - a[l] * a[l]);
            }
            for l in 0..GROUP {
                if live[l] == 0.0 {
                    a[l] = 0.0;
                    d[l] = 0.0;
                }
            }
            for (i, ui) in u[..n].iter().enumerate() {
                let col = &mut jt[(i * h + j) * ld + s0..(i * h + j) * ld + s0 + GROUP];
                for l in 0..GROUP {
                    col[l] = d[l] * ui[l];
                }
            }
            jt[(n * h + j) * ld + s0..(n * h + j) * ld + s0 + GROUP].copy_from_slice(&d);
            jt[(n * h + h + j) * ld + s0..(n * h + h + j) * ld + s0 + GROUP].copy_from_slice(&a);
        }
        jt[(n * h + 2 * h) * ld + s0..(n * h + 2 * h) * ld + s0 + GROUP].copy_from_slice(&live);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// [`forward_rows`] (the AVX2 kernel on a CPU with AVX2 and without AVX-512F) and
    /// [`forward_rows_baseline`] give the bits of the portable build of `forward_n` (compiled
    /// here for the baseline x86-64, without AVX): outputs and kept activations, 1, 2 and 5
    /// inputs, 1 to 33 neurons, block lengths with and without a partial last group, inputs
    /// inside and far outside the normalised range (saturated units).
    #[test]
    fn forward_rows_equal_portable_bitwise() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1404);
        for n in [1, 2, 5] {
            for h in [1, 2, 7, 8, 9, 10, 13, 16, 20, 33] {
                let layout = Layout::new(n, &[h]).expect("valid");
                let params: Vec<f64> = (0..layout.n_params())
                    .map(|_| rng.random_range(-3.0..3.0))
                    .collect();
                for rows in [1, 7, 8, 9, 128, 131] {
                    let scale = if rows % 2 == 0 { 1.0 } else { 30.0 };
                    let inputs: Vec<f64> = (0..rows * n)
                        .map(|_| scale * rng.random_range(-1.0..1.0))
                        .collect();
                    let ld = padded(rows);
                    let mut want = (vec![0.0; rows], vec![0.0; h * ld]);
                    match n {
                        1 => forward_n::<1, 0>(
                            &layout,
                            &params,
                            &inputs,
                            &mut want.0,
                            Some(&mut want.1),
                        ),
                        2 => forward_n::<2, 0>(
                            &layout,
                            &params,
                            &inputs,
                            &mut want.0,
                            Some(&mut want.1),
                        ),
                        _ => forward_n::<MAX_INPUTS, 0>(
                            &layout,
                            &params,
                            &inputs,
                            &mut want.0,
                            Some(&mut want.1),
                        ),
                    }
                    let mut got = (vec![0.0; rows], vec![f64::NAN; h * ld]);
                    forward_rows(&layout, &params, &inputs, &mut got.0, Some(&mut got.1));
                    let mut base = (vec![0.0; rows], vec![f64::NAN; h * ld]);
                    forward_rows_baseline(
                        &layout,
                        &params,
                        &inputs,
                        &mut base.0,
                        Some(&mut base.1),
                    );
                    #[cfg(target_arch = "x86_64")]
                    if std::is_x86_feature_detected!("avx2") {
                        // the AVX2 kernel itself, also on a CPU with AVX-512F
                        let mut k = vec![f64::NAN; h * ld];
                        let mut y = vec![0.0; rows];
                        assert!(super::super::kernels::forward_rows_avx2(
                            &layout,
                            &params,
                            &inputs,
                            &mut y,
                            Some(&mut k)
                        ));
                        assert_eq!(y, want.0);
                        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert_eq!(bits(&y), bits(&want.0), "{n} {h} {rows}");
                        assert_eq!(bits(&k), bits(&want.1), "{n} {h} {rows}");
                    }
                    let mut no_keep = vec![0.0; rows];
                    forward_rows(&layout, &params, &inputs, &mut no_keep, None);
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert!(want.0.iter().all(|y| y.is_finite()));
                    assert_eq!(
                        bits(&got.0),
                        bits(&want.0),
                        "{n} inputs, {h} neurons, {rows} rows"
                    );
                    assert_eq!(
                        bits(&no_keep),
                        bits(&want.0),
                        "{n} inputs, {h} neurons, {rows} rows"
                    );
                    assert_eq!(
                        bits(&base.0),
                        bits(&want.0),
                        "{n} inputs, {h} neurons, {rows} rows"
                    );
                    assert_eq!(
                        bits(&got.1),
                        bits(&want.1),
                        "{n} inputs, {h} neurons, {rows} rows"
                    );
                    assert_eq!(
                        bits(&base.1),
                        bits(&want.1),
                        "{n} inputs, {h} neurons, {rows} rows"
                    );
                }
            }
        }
    }
}

//! The Gram matrix of a block of the transposed Jacobian, the trainer's hot product:
//! `C += A A^T` for `A` with `rows` rows of `m` samples (row stride `ld`), lower triangle only.
//!
//! A blocked kernel: the rows are taken four at a time, and each 4 x 4 tile of `C` on or
//! below the diagonal is summed over the samples in [`LANES`] partial sums per entry (sample
//! `s` goes to partial sum `s % LANES`) by fused multiply-adds, then the partial sums are added
//! pairwise. With AVX-512 one tile is 16 vector accumulators held in registers for the whole
//! pass; the AVX2 build sums the same tile two rows at a time, and for those the lanes 0-3 of
//! every partial sum over all the samples, then the lanes 4-7 (8 accumulators of 4 lanes, 6
//! loads per 8 fused multiply-adds; the tile one row at a time with all 8 lanes, kept as the
//! portable build and the benchmarks' baseline, needs 10), the same operations in the same
//! order, so every build gives the same bits (FMA is exact in each; the portable build, for
//! CPUs without FMA, computes the same fused operations in software and is slow).

use multiversion::multiversion;
use multiversion::target::match_target;

/// Partial sums per entry (the vector width of AVX-512 in doubles).
pub const LANES: usize = 8;
/// Rows of a tile: `rows` must be a multiple of it.
pub const TILE: usize = 4;

/// `c[p * rows + q][l] += sum_{s = l mod LANES} a[p * ld + s] * a[q * ld + s]` for
/// `q <= p < rows`, `s < m` (`rows` a multiple of [`TILE`], `m` of [`LANES`]): the Gram
/// matrix in [`LANES`] partial sums per entry, one fused multiply-add after another in sample
/// order, so that blocks can be added up without a reduction per block ([`reduce_lower`] at
/// the end). Entries above the diagonal get the same sums in the diagonal tiles and are left
/// as they are elsewhere.
#[multiversion(targets("x86_64+avx512f+fma", "x86_64+avx2+fma"))]
pub fn gram_lower(a: &[f64], rows: usize, ld: usize, m: usize, c: &mut [[f64; LANES]]) {
    match_target! {
        "x86_64+avx512f" => tiles::<TILE, false>(a, rows, ld, m, c),
        "x86_64+avx2" => tiles_half::<false>(a, rows, ld, m, c),
        _ => tiles::<1, false>(a, rows, ld, m, c),
    }
}

/// [`gram_lower`] as before the AVX2 kernel of half tiles (each tile one row at a time, all 8
/// lanes), the same bits: for the benchmarks' same-run baseline, not for use.
#[doc(hidden)]
#[multiversion(targets("x86_64+avx512f+fma", "x86_64+avx2+fma"))]
pub fn gram_lower_baseline(a: &[f64], rows: usize, ld: usize, m: usize, c: &mut [[f64; LANES]]) {
    match_target! {
        "x86_64+avx512f" => tiles::<TILE, false>(a, rows, ld, m, c),
        _ => tiles::<1, false>(a, rows, ld, m, c),
    }
}

/// [`gram_lower`] on partial sums that start at zero: `c`'s entries on and below the diagonal
/// (in whole tiles) are overwritten, not read. The same bits as zeroing `c` and calling
/// [`gram_lower`] (a fused multiply-add onto +0 is the rounded product), without the zeroing
/// and the loads: the first block of a sum.
#[multiversion(targets("x86_64+avx512f+fma", "x86_64+avx2+fma"))]
pub fn gram_lower_first(a: &[f64], rows: usize, ld: usize, m: usize, c: &mut [[f64; LANES]]) {
    match_target! {
        "x86_64+avx512f" => tiles::<TILE, true>(a, rows, ld, m, c),
        "x86_64+avx2" => tiles_half::<true>(a, rows, ld, m, c),
        _ => tiles::<1, true>(a, rows, ld, m, c),
    }
}

/// The pairwise sum of the partial sums of the lower triangle of `c` (as [`gram_lower`]
/// leaves it): `out(p, q)` for `q <= p < n`, `n <= rows`.
pub fn reduce_lower(
    c: &[[f64; LANES]],
    rows: usize,
    n: usize,
    mut out: impl FnMut(usize, usize, f64),
) {
    for p in 0..n {
        for q in 0..=p {
            out(p, q, reduce(&c[p * rows + q]));
        }
    }
}

#[inline(always)]
fn reduce(acc: &[f64; LANES]) -> f64 {
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))
}

/// The tiles, `TI` of their rows per pass over the samples; with `FIRST` the partial sums
/// start at zero instead of `c`.
#[inline(always)]
fn tiles<const TI: usize, const FIRST: bool>(
    a: &[f64],
    rows: usize,
    ld: usize,
    m: usize,
    c: &mut [[f64; LANES]],
) {
    assert!(rows % TILE == 0 && m % LANES == 0 && m <= ld && a.len() >= (rows - 1) * ld + m);
    assert!(c.len() >= rows * rows);
    for pt in (0..rows).step_by(TILE) {
        for qt in (0..=pt).step_by(TILE) {
            for p0 in (pt..pt + TILE).step_by(TI) {
                let mut acc: [[[f64; LANES]; TILE]; TI] = std::array::from_fn(|i| {
                    std::array::from_fn(|j| {
                        if FIRST {
                            [0.0; LANES]
                        } else {
                            c[(p0 + i) * rows + qt + j]
                        }
                    })
                });
                let ps: [&[f64]; TI] = std::array::from_fn(|i| &a[(p0 + i) * ld..][..m]);
                let qs: [&[f64]; TILE] = std::array::from_fn(|j| &a[(qt + j) * ld..][..m]);
                for s in (0..m).step_by(LANES) {
                    let qv: [[f64; LANES]; TILE] = std::array::from_fn(|j| {
                        qs[j][s..s + LANES].try_into().unwrap_or([0.0; LANES])
                    });
                    for i in 0..TI {
                        let pv: [f64; LANES] =
                            ps[i][s..s + LANES].try_into().unwrap_or([0.0; LANES]);
                        for j in 0..TILE {
                            for l in 0..LANES {
                                acc[i][j][l] = pv[l].mul_add(qv[j][l], acc[i][j][l]);
                            }
                        }
                    }
                }
                for (i, acc_i) in acc.iter().enumerate() {
                    for (j, acc_ij) in acc_i.iter().enumerate() {
                        c[(p0 + i) * rows + qt + j] = *acc_ij;
                    }
                }
            }
        }
    }
}

/// Half the lanes of a partial-sum array: one AVX2 register.
const HALF: usize = LANES / 2;

/// [`tiles`] for AVX2 (16 registers of 4 lanes): each tile two rows at a time and, for
/// those, the lanes 0-3 of the partial sums over all the samples, then the lanes 4-7 (2 x 4
/// entries x 4 lanes: 8 accumulators, 4 registers of `q` rows, and 6 loads per 8 fused
/// multiply-adds where [`tiles`]`::<1, _>` needs 10). Lane `l`'s partial sum takes the same
/// fused multiply-adds in the same sample order either way, so the bits are those of
/// [`tiles`].
#[inline(always)]
fn tiles_half<const FIRST: bool>(
    a: &[f64],
    rows: usize,
    ld: usize,
    m: usize,
    c: &mut [[f64; LANES]],
) {
    const TI: usize = 2;
    assert!(rows % TILE == 0 && m % LANES == 0 && m <= ld && a.len() >= (rows - 1) * ld + m);
    assert!(c.len() >= rows * rows);
    for pt in (0..rows).step_by(TILE) {
        for qt in (0..=pt).step_by(TILE) {
            for p0 in (pt..pt + TILE).step_by(TI) {
                let ps: [&[f64]; TI] = std::array::from_fn(|i| &a[(p0 + i) * ld..][..m]);
                let qs: [&[f64]; TILE] = std::array::from_fn(|j| &a[(qt + j) * ld..][..m]);
                for h in [0, HALF] {
                    let mut acc: [[[f64; HALF]; TILE]; TI] = std::array::from_fn(|i| {
                        std::array::from_fn(|j| {
                            if FIRST {
                                [0.0; HALF]
                            } else {
                                c[(p0 + i) * rows + qt + j][h..h + HALF]
                                    .try_into()
                                    .unwrap_or([0.0; HALF])
                            }
                        })
                    });
                    for s in (h..m).step_by(LANES) {
                        let qv: [[f64; HALF]; TILE] = std::array::from_fn(|j| {
                            qs[j][s..s + HALF].try_into().unwrap_or([0.0; HALF])
                        });
                        for i in 0..TI {
                            let pv: [f64; HALF] =
                                ps[i][s..s + HALF].try_into().unwrap_or([0.0; HALF]);
                            for j in 0..TILE {
                                for l in 0..HALF {
                                    acc[i][j][l] = pv[l].mul_add(qv[j][l], acc[i][j][l]);
                                }
                            }
                        }
                    }
                    for (i, acc_i) in acc.iter().enumerate() {
                        for (j, acc_ij) in acc_i.iter().enumerate() {
                            c[(p0 + i) * rows + qt + j][h..h + HALF].copy_from_slice(acc_ij);
                        }
                    }
                }
            }
        }
    }
}

/// `iters` rounds of 12 independent vector FMA chains of [`LANES`] doubles (in registers):
/// 12 x 8 x 2 flops per round, the machine's peak when the FMA units are the limit.
#[multiversion(targets("x86_64+avx512f+fma", "x86_64+avx2+fma"))]
pub fn peak_fma(iters: usize) -> f64 {
    let mut acc = [[0.0f64; LANES]; 12];
    for (k, a) in acc.iter_mut().enumerate() {
        a[0] = k as f64;
    }
    let (x, y) = (
        std::hint::black_box(0.999_999_9),
        std::hint::black_box(1e-9),
    );
    for _ in 0..iters {
        for a in acc.iter_mut() {
            for v in a.iter_mut() {
                *v = v.mul_add(x, y);
            }
        }
    }
    acc.iter().flatten().sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against plain dot products, summed in the same order (so exactly) and in index order
    /// (to rounding).
    #[test]
    fn gram_matches_dot_products() {
        let (rows, ld, m) = (12, 40, 32);
        let a: Vec<f64> = (0..rows * ld)
            .map(|k| ((k * 7919) % 1000) as f64 / 500.0 - 1.0)
            .collect();
        // two blocks: the second half of the samples goes on from the first
        let mut c = vec![[0.0; LANES]; rows * rows];
        gram_lower(&a, rows, ld, m / 2, &mut c);
        gram_lower(&a[m / 2..], rows, ld, m / 2, &mut c);
        let mut checked = 0;
        reduce_lower(&c, rows, rows, |p, q, g| {
            let mut acc = [0.0; LANES];
            for s in 0..m {
                acc[s % LANES] = a[p * ld + s].mul_add(a[q * ld + s], acc[s % LANES]);
            }
            assert_eq!(g.to_bits(), reduce(&acc).to_bits(), "{p} {q}");
            let plain: f64 = (0..m).map(|s| a[p * ld + s] * a[q * ld + s]).sum();
            assert!((g - plain).abs() < 1e-12 * m as f64);
            checked += 1;
        });
        assert_eq!(checked, rows * (rows + 1) / 2);
        // the first block without zeroing: same bits over stale values
        let mut d = vec![[f64::NAN; LANES]; rows * rows];
        gram_lower_first(&a, rows, ld, m / 2, &mut d);
        gram_lower(&a[m / 2..], rows, ld, m / 2, &mut d);
        reduce_lower(&d, rows, rows, |p, q, g| {
            assert_eq!(g.to_bits(), reduce(&c[p * rows + q]).to_bits(), "{p} {q}");
        });
    }
}

//! The block product `y = a·diag(m)·x + b·(K·x)` row by row: the implicit step's operator,
//! in double precision or from the single-precision upper and mirrored lower blocks (each block
//! product in f32, the row sums in f64; AVX where the CPU has it, with the same results).

use super::BlockCsr;
use nalgebra::Vector3;

/// Rows `first..` of `y = a·diag(m)·x + b·(K·x)` into `ys` (whole rows), returning their part
/// of `x·y`; compiled for AVX2 too (the same operations in the same order: the same results).
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
pub(super) fn shifted_rows(
    m: &BlockCsr,
    first: usize,
    x32: &[[f32; 4]],
    xv: &[Vector3<f64>],
    a: f64,
    mass: &[f64],
    b: f64,
    ys: &mut [f64],
) -> f64 {
    let mut d = 0.0;
    for (i, out) in ys.chunks_exact_mut(3).enumerate() {
        let r = first + i;
        let mut acc = Vector3::zeros();
        let (lo, hi) = (m.row_ptr[r], m.row_ptr[r + 1]);
        if m.single {
            // Each block product in f32, the row sum in f64: upper blocks of the row, then
            // its lower blocks (the transposed copies of upper blocks of earlier rows).
            let (ulo, uhi) = (m.up_ptr[r], m.up_ptr[r + 1]);
            let mut acc64 = [0.0f64; 4];
            let cols = m.cols[m.diag[r]..hi].iter().copied();
            multiversion::target::match_target! {
                // SAFETY: this clone of the function is compiled for (and only called on) AVX.
                "x86_64+avx" => unsafe { row_blocks_avx(&m.vals32, ulo..uhi, cols, x32, &mut acc64) },
                _ => row_blocks(&m.vals32, ulo..uhi, cols, x32, &mut acc64),
            }
            let (llo, lhi) = (m.lower_ptr[r], m.lower_ptr[r + 1]);
            let lcols = m.lower[llo..lhi].iter().map(|&(_, j)| j);
            multiversion::target::match_target! {
                // SAFETY: as above.
                "x86_64+avx" => unsafe { row_blocks_avx(&m.low32, llo..lhi, lcols, x32, &mut acc64) },
                _ => row_blocks(&m.low32, llo..lhi, lcols, x32, &mut acc64),
            }
            acc = Vector3::new(acc64[0], acc64[1], acc64[2]);
        } else {
            for k in lo..hi {
                acc += m.vals[k] * xv[m.cols[k] as usize];
            }
        }
        let res = acc * b + xv[r] * (a * mass[r]);
        out[0] = res.x;
        out[1] = res.y;
        out[2] = res.z;
        d += res.dot(&xv[r]);
    }
    d
}

/// Adds the products of the single-precision blocks `blocks` of `vals` (column-major, 9 floats
/// each, 3 floats of padding after the last) with `x32` at `cols` to `acc`: each product in f32
/// (`(c₀·v₀ + c₁·v₁) + c₂·v₂` per lane), summed in f64. The 4th lane is not used.
#[inline(always)]
fn row_blocks(
    vals: &[f32],
    blocks: std::ops::Range<usize>,
    cols: impl Iterator<Item = u32>,
    x32: &[[f32; 4]],
    acc: &mut [f64; 4],
) {
    for (k, col) in blocks.zip(cols) {
        let b = &vals[9 * k..9 * k + 9];
        let c0 = [b[0], b[1], b[2], 0.0];
        let c1 = [b[3], b[4], b[5], 0.0];
        let c2 = [b[6], b[7], b[8], 0.0];
        let v = &x32[col as usize];
        for l in 0..4 {
            acc[l] += (c0[l] * v[0] + c1[l] * v[1] + c2[l] * v[2]) as f64;
        }
    }
}

/// [`row_blocks`] in AVX: each column loaded as 4 lanes (the 4th overlaps the next column or
/// the padding, and its result is not used), the same operations per lane in the same order,
/// so the first three lanes are the same to the bit.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn row_blocks_avx(
    vals: &[f32],
    blocks: std::ops::Range<usize>,
    cols: impl Iterator<Item = u32>,
    x32: &[[f32; 4]],
    acc: &mut [f64; 4],
) {
    use std::arch::x86_64::*;
    assert!(blocks.start <= blocks.end && 9 * blocks.end + 3 <= vals.len());
    // SAFETY: the assertion keeps every 4-float load (at most 9·end + 3) inside `vals`;
    // `acc` holds 4 doubles.
    unsafe {
        let mut a = _mm256_loadu_pd(acc.as_ptr());
        for (k, col) in blocks.zip(cols) {
            let b = vals.as_ptr().add(9 * k);
            let v = &x32[col as usize];
            let p = _mm_add_ps(
                _mm_add_ps(
                    _mm_mul_ps(_mm_loadu_ps(b), _mm_set1_ps(v[0])),
                    _mm_mul_ps(_mm_loadu_ps(b.add(3)), _mm_set1_ps(v[1])),
                ),
                _mm_mul_ps(_mm_loadu_ps(b.add(6)), _mm_set1_ps(v[2])),
            );
            a = _mm256_add_pd(a, _mm256_cvtps_pd(p));
        }
        _mm256_storeu_pd(acc.as_mut_ptr(), a);
    }
}

//! The kernels under the MLP: row-major f32 matrix products on `gemm`, and the fused
//! element-wise passes (bias and activation, activation derivative and bias gradient, column
//! sums), each compiled for the baseline, AVX2 and AVX-512 and picked at run time.
use super::activation::{Activation, elu, elu_grad, relu, relu_grad, tanh, tanh_grad};
use super::par::Par;
use rayon::prelude::*;

/// Rows per chunk of the element-wise passes. Bias gradients are summed per chunk and then
/// over the chunks in order, so the result does not depend on the number of threads.
pub(super) const CHUNK_ROWS: usize = 64;
/// Element-wise passes smaller than this many numbers run on one thread.
pub(super) const PAR_MIN_ELEMS: usize = 1 << 15;

// ---------------------------------------------------------------------------------------------
// Matrix products (all row-major, f32).

/// `y [m x n] = x [m x k] * w [k x n]`.
pub(super) fn matmul(y: &mut [f32], x: &[f32], w: &[f32], m: usize, k: usize, n: usize, par: Par) {
    assert!(y.len() >= m * n && x.len() >= m * k && w.len() >= k * n);
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: the strides describe row-major matrices that lie inside the three slices (checked
    // above); `y` is borrowed mutably, so it does not overlap `x` or `w`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            y.as_mut_ptr(),
            1,
            n as isize,
            false,
            x.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            1,
            n as isize,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            par.to_gemm(),
        );
    }
}

/// `g [k x n] += x^T * d`, with `x [m x k]` and `d [m x n]` (the weight gradient; `m` = batch).
pub(super) fn matmul_tn_acc(
    g: &mut [f32],
    x: &[f32],
    d: &[f32],
    m: usize,
    k: usize,
    n: usize,
    par: Par,
) {
    assert!(g.len() >= k * n && x.len() >= m * k && d.len() >= m * n);
    if k == 0 || n == 0 || m == 0 {
        return;
    }
    // SAFETY: as in `matmul`; the left operand is `x` read transposed (row stride 1, column
    // stride k), a `[k x m]` view inside `x`.
    unsafe {
        gemm::gemm(
            k,
            n,
            m,
            g.as_mut_ptr(),
            1,
            n as isize,
            true,
            x.as_ptr(),
            k as isize,
            1,
            d.as_ptr(),
            1,
            n as isize,
            1.0f32,
            1.0f32,
            false,
            false,
            false,
            par.to_gemm(),
        );
    }
}

/// `dx [m x n] = d [m x k] * w^T`, with `w [n x k]` row-major (the input gradient: `w` is the
/// layer's `[in x out]` weight, `k` = out, `n` = in).
pub(super) fn matmul_nt(
    dx: &mut [f32],
    d: &[f32],
    w: &[f32],
    m: usize,
    k: usize,
    n: usize,
    par: Par,
) {
    assert!(dx.len() >= m * n && d.len() >= m * k && w.len() >= n * k);
    if m == 0 || n == 0 {
        return;
    }
    // SAFETY: as in `matmul`; the right operand is `w` read transposed (column stride k, row
    // stride 1), a `[k x n]` view inside `w`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dx.as_mut_ptr(),
            1,
            n as isize,
            false,
            d.as_ptr(),
            1,
            k as isize,
            w.as_ptr(),
            k as isize,
            1,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            par.to_gemm(),
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Fused element-wise passes.
//
// Each pass works on blocks of whole rows; a block kernel is compiled three times, for the
// baseline target, with AVX2 and with AVX-512 enabled (the widest the CPU has is picked at run
// time). All builds do the same f32 operations in the same order (Rust never contracts a*b+c
// into an FMA), so they give identical results.

/// Threads to use for an element-wise pass over `len` numbers.
pub(super) fn ew_threads(par: Par, len: usize) -> usize {
    if len < PAR_MIN_ELEMS {
        1
    } else {
        par.threads()
    }
}

/// Whether the AVX2 builds of the block kernels may run.
#[inline]
pub(super) fn use_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the AVX-512 builds of the block kernels may run.
#[inline]
pub(super) fn use_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Declares a block kernel `$name` that runs the AVX-512 build `$wide` or the AVX2 build `$avx`
/// of the `#[inline(always)]` body `$imp` where the CPU has them, the baseline build elsewhere.
macro_rules! dispatch {
    ($name:ident, $avx:ident, $wide:ident, $imp:ident, ($($arg:ident: $ty:ty),*)) => {
        pub(super) fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                if use_avx512() {
                    // SAFETY: the CPU supports AVX-512F (checked at run time).
                    return unsafe { $wide($($arg),*) };
                }
                if use_avx2() {
                    // SAFETY: the CPU supports AVX2 (checked at run time).
                    return unsafe { $avx($($arg),*) };
                }
            }
            $imp($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        pub(super) fn $avx($($arg: $ty),*) {
            $imp($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        pub(super) fn $wide($($arg: $ty),*) {
            $imp($($arg),*)
        }
    };
}

dispatch!(bias_act_block, bias_act_block_avx2, bias_act_block_avx512, bias_act_block_impl,
    (y: &mut [f32], b: &[f32], act: Option<Activation>));
dispatch!(col_sums_block, col_sums_block_avx2, col_sums_block_avx512, col_sums_block_impl,
    (d: &[f32], pg: &mut [f32], width: usize));
dispatch!(act_grad_block, act_grad_block_avx2, act_grad_block_avx512, act_grad_block_impl,
    (d: &mut [f32], y: &[f32], pg: &mut [f32], width: usize, act: Activation));

/// `y = act(y + b)` on every row of a block (`act = None`: just the bias).
#[inline(always)]
pub(super) fn bias_act_block_impl(y: &mut [f32], b: &[f32], act: Option<Activation>) {
    #[inline(always)]
    fn rows(y: &mut [f32], b: &[f32], f: impl Fn(f32) -> f32) {
        for r in y.chunks_exact_mut(b.len()) {
            for (v, &bb) in r.iter_mut().zip(b) {
                *v = f(*v + bb);
            }
        }
    }
    match act {
        None => rows(y, b, |z| z),
        Some(Activation::Elu) => rows(y, b, elu),
        Some(Activation::Tanh) => rows(y, b, tanh),
        Some(Activation::Relu) => rows(y, b, relu),
    }
}

/// Column sums of a block of rows: one `width`-long partial in `pg` per `CHUNK_ROWS` rows.
#[inline(always)]
pub(super) fn col_sums_block_impl(d: &[f32], pg: &mut [f32], width: usize) {
    for (dc, pc) in d.chunks(CHUNK_ROWS * width).zip(pg.chunks_exact_mut(width)) {
        pc.fill(0.0);
        for r in dc.chunks_exact(width) {
            for (p, &v) in pc.iter_mut().zip(r) {
                *p += v;
            }
        }
    }
}

/// In place `d = d * act'(y)` on a block of rows, with the column sums of the new `d` per
/// `CHUNK_ROWS` rows in `pg`.
#[inline(always)]
pub(super) fn act_grad_block_impl(
    d: &mut [f32],
    y: &[f32],
    pg: &mut [f32],
    width: usize,
    act: Activation,
) {
    #[inline(always)]
    fn go(d: &mut [f32], y: &[f32], pg: &mut [f32], width: usize, deriv: impl Fn(f32) -> f32) {
        let step = CHUNK_ROWS * width;
        for ((dc, yc), pc) in d
            .chunks_mut(step)
            .zip(y.chunks(step))
            .zip(pg.chunks_exact_mut(width))
        {
            pc.fill(0.0);
            for (dr, yr) in dc.chunks_exact_mut(width).zip(yc.chunks_exact(width)) {
                for ((dv, &yv), p) in dr.iter_mut().zip(yr).zip(pc.iter_mut()) {
                    let g = *dv * deriv(yv);
                    *dv = g;
                    *p += g;
                }
            }
        }
    }
    match act {
        Activation::Elu => go(d, y, pg, width, elu_grad),
        Activation::Tanh => go(d, y, pg, width, tanh_grad),
        Activation::Relu => go(d, y, pg, width, relu_grad),
    }
}

/// `y = act(y + b)` per row of `y [rows x width]` (`act = None`: just the bias).
pub(super) fn bias_act(y: &mut [f32], b: &[f32], width: usize, act: Option<Activation>, par: Par) {
    debug_assert_eq!(b.len(), width);
    let threads = ew_threads(par, y.len());
    if threads <= 1 {
        bias_act_block(y, b, act);
    } else {
        let per = (y.len() / width).div_ceil(threads) * width;
        y.par_chunks_mut(per)
            .for_each(|blk| bias_act_block(blk, b, act));
    }
}

/// Column sums of `d [rows x width]`, added into `gb [width]`: per chunk of `CHUNK_ROWS` rows
/// into `partials`, then over the chunks in order (identical for any thread count).
pub(super) fn col_sums(d: &[f32], width: usize, partials: &mut [f32], gb: &mut [f32], par: Par) {
    let chunks = (d.len() / width).div_ceil(CHUNK_ROWS);
    let partials = &mut partials[..chunks * width];
    let threads = ew_threads(par, d.len());
    if threads <= 1 {
        col_sums_block(d, partials, width);
    } else {
        let per = chunks.div_ceil(threads);
        d.par_chunks(per * CHUNK_ROWS * width)
            .zip(partials.par_chunks_mut(per * width))
            .for_each(|(dg, pg)| col_sums_block(dg, pg, width));
    }
    add_partials(partials, gb);
}

pub(super) fn add_partials(partials: &[f32], gb: &mut [f32]) {
    for pc in partials.chunks_exact(gb.len()) {
        for (g, &p) in gb.iter_mut().zip(pc) {
            *g += p;
        }
    }
}

/// In place `d = d * act'(y)` over `[rows x width]` (`y`: the activation outputs), and the column
/// sums of the new `d` added into `gb` (the bias gradient), in one pass.
pub(super) fn act_grad_bias(
    d: &mut [f32],
    y: &[f32],
    width: usize,
    act: Activation,
    partials: &mut [f32],
    gb: &mut [f32],
    par: Par,
) {
    debug_assert_eq!(d.len(), y.len());
    let chunks = (d.len() / width).div_ceil(CHUNK_ROWS);
    let partials = &mut partials[..chunks * width];
    let threads = ew_threads(par, d.len());
    if threads <= 1 {
        act_grad_block(d, y, partials, width, act);
    } else {
        let per = chunks.div_ceil(threads);
        let step = per * CHUNK_ROWS * width;
        d.par_chunks_mut(step)
            .zip(y.par_chunks(step))
            .zip(partials.par_chunks_mut(per * width))
            .for_each(|((dg, yg), pg)| act_grad_block(dg, yg, pg, width, act));
    }
    add_partials(partials, gb);
}

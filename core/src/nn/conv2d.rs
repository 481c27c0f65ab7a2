//! 2-D convolution (cross-correlation, PyTorch semantics) on CHW tensors.

use super::{ShapeError, check};
use crate::arch::{CONV_BLOCK, Chw, ConvSpec, PhaseGrid};

/// A 2-D convolution with equal stride and zero padding on both axes, `H ≠ W` allowed.
///
/// Implementation (no im2col): the padded input is split into stride-phase planes
/// ([`PhaseGrid`]), in which every kernel tap reads one contiguous run over the output pixels.
/// Each output is `b + Σ_k W[oc, k] · x_k` accumulated in the reference order (bias, then taps
/// in weight order), vectorised across [`CONV_BLOCK`] output pixels and several filters at a
/// time — 4 filters with AVX on x86-64 ([`crate::cpu`]), 2 otherwise. The optimised and the
/// naive convolution therefore agree up to the sign of zero, and every path gives the same bits.
#[derive(Clone, Copy, Debug)]
pub struct Conv2d<'w> {
    weight: &'w [f32],
    bias: &'w [f32],
    spec: ConvSpec,
    input: Chw,
    output: Chw,
    grid: PhaseGrid,
}

impl<'w> Conv2d<'w> {
    /// A convolution of `spec` over inputs of shape `input`.
    ///
    /// # Errors
    /// [`ShapeError`] if the kernel does not fit the padded input, the stride is 0, or the weight
    /// (`[out, in, kh, kw]`) or bias (`[out]`) lengths are wrong.
    pub fn new(
        weight: &'w [f32],
        bias: &'w [f32],
        spec: ConvSpec,
        input: Chw,
    ) -> Result<Self, ShapeError> {
        let (c, h, w) = input;
        if spec.stride == 0 {
            return Err(ShapeError { what: "conv stride", expected: 1, found: 0 });
        }
        check("conv kernel height", spec.kernel_h.min(h + 2 * spec.padding), spec.kernel_h)?;
        check("conv kernel width", spec.kernel_w.min(w + 2 * spec.padding), spec.kernel_w)?;
        check("conv weight", spec.out_channels * c * spec.kernel_h * spec.kernel_w, weight.len())?;
        check("conv bias", spec.out_channels, bias.len())?;
        let (ho, wo) = spec.out_dims(h, w);
        let grid = spec.phases(input);
        Ok(Self { weight, bias, spec, input, output: (spec.out_channels, ho, wo), grid })
    }

    /// Input shape.
    pub fn input(&self) -> Chw {
        self.input
    }
    /// Output shape.
    pub fn output(&self) -> Chw {
        self.output
    }
    /// Length of the scratch [`Conv2d::forward`] needs ([`ConvSpec::scratch`]): the phase
    /// planes, the output staging and the tap offsets.
    pub fn scratch_len(&self) -> usize {
        self.spec.scratch(self.input)
    }

    /// `y = conv(x) + b`.
    ///
    /// # Shapes
    /// `x: [in, h, w]`, `y: [out, h', w']`, `scratch: ≥ scratch_len()`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, x: &[f32], y: &mut [f32], scratch: &mut [f32]) -> Result<(), ShapeError> {
        let (c, h, w) = self.input;
        let (co, ho, wo) = self.output;
        check("conv input", c * h * w, x.len())?;
        check("conv output", co * ho * wo, y.len())?;
        let n = self.scratch_len();
        let have = scratch.len();
        let scratch = scratch.get_mut(..n).ok_or(ShapeError {
            what: "conv scratch",
            expected: n,
            found: have,
        })?;
        let g = self.grid;
        if ho * wo == 0 || g.span == 0 {
            return Ok(());
        }
        let (planes, rest) = scratch.split_at_mut(g.planes * g.plane);
        let (staging, table) = rest.split_at_mut(co * g.span);
        fill_phases(x, self.input, &self.spec, &g, planes, 0.0);
        let planes: &[f32] = planes;
        let taps = Taps { c, kh: self.spec.kernel_h, kw: self.spec.kernel_w, grid: g, table: &[] };
        let taps = taps.tabulated(bytemuck::cast_slice_mut(table));

        // Filters in groups (4 with AVX, else 2), then one at a time. The AVX kernel reads
        // unchecked, so its bounds are checked here, once per call.
        let k_len = taps.len();
        #[cfg(target_arch = "x86_64")]
        let avx = crate::cpu::avx2() && taps.fits([k_len; 4], planes.len());
        #[cfg(not(target_arch = "x86_64"))]
        let avx = false;
        let group = if avx { 4 } else { 2 };
        let mut outs = staging.chunks_exact_mut(g.span);
        let mut filters = self.weight.chunks_exact(k_len).zip(self.bias);
        let mut left = co;
        while left > 0 {
            if group == 4 && left >= 4 {
                let (Some(o0), Some(o1), Some(o2), Some(o3)) =
                    (outs.next(), outs.next(), outs.next(), outs.next())
                else {
                    break;
                };
                let (Some(f0), Some(f1), Some(f2), Some(f3)) =
                    (filters.next(), filters.next(), filters.next(), filters.next())
                else {
                    break;
                };
                run_filters([o0, o1, o2, o3], [f0, f1, f2, f3], planes, &taps, avx);
                left -= 4;
            } else if left >= 2 {
                let (Some(o0), Some(o1), Some(f0), Some(f1)) =
                    (outs.next(), outs.next(), filters.next(), filters.next())
                else {
                    break;
                };
                run_filters([o0, o1], [f0, f1], planes, &taps, avx);
                left -= 2;
            } else {
                let (Some(o0), Some(f0)) = (outs.next(), filters.next()) else { break };
                run_filters([o0], [f0], planes, &taps, avx);
                left -= 1;
            }
        }

        keep_valid(staging, y, &g, (ho, wo), |v| v);
        Ok(())
    }
}

/// Copies the valid columns (`ox < w'`) of each staged output row (rows `grid.width` apart in
/// `staging`, one channel every `grid.span`) into the CHW output `y`, converted by `f`.
pub(crate) fn keep_valid<S: Copy, T>(
    staging: &[S],
    y: &mut [T],
    grid: &PhaseGrid,
    (ho, wo): (usize, usize),
    f: impl Fn(S) -> T,
) {
    if ho * wo == 0 || grid.span == 0 {
        return;
    }
    for (yrow, srow) in y.chunks_exact_mut(ho * wo).zip(staging.chunks_exact(grid.span)) {
        for (yline, sline) in yrow.chunks_exact_mut(wo).zip(srow.chunks(grid.width.max(1))) {
            yline.iter_mut().zip(sline).for_each(|(d, &v)| *d = f(v));
        }
    }
}

/// Fills the phase planes of `x` ([`PhaseGrid`]): padding and the positions past the input hold
/// `pad`, the rest the input converted to `T` (f32 as is, int8 widened to int16).
pub(crate) fn fill_phases<S: Copy, T: Copy + From<S>>(
    x: &[S],
    input: Chw,
    spec: &ConvSpec,
    grid: &PhaseGrid,
    planes: &mut [T],
    pad: T,
) {
    let (c, h, w) = input;
    let (s, p, wp) = (grid.stride, spec.padding, grid.width);
    if wp == 0 || grid.plane == 0 {
        return;
    }
    // Splitting whole input rows pays for the widening int8 → int16 copy; for f32 the per-plane
    // strided copy measured faster (criterion, the shipped student: 47 vs 53 µs).
    if p == 0 && s <= 4 && core::mem::size_of::<S>() < core::mem::size_of::<T>() {
        planes.fill(pad);
        match s {
            1 => split_rows::<S, T, 1>(x, input, grid, planes),
            2 => split_rows::<S, T, 2>(x, input, grid, planes),
            3 => split_rows::<S, T, 3>(x, input, grid, planes),
            _ => split_rows::<S, T, 4>(x, input, grid, planes),
        }
        return;
    }
    let mut it = planes.chunks_exact_mut(grid.plane);
    for ic in 0..c {
        for py in 0..s {
            for px in 0..s {
                let Some(plane) = it.next() else { return };
                plane.fill(pad);
                // First column q whose padded x = q·s + px is inside the input (x ≥ p).
                let q0 = p.saturating_sub(px).div_ceil(s);
                let ix0 = (q0 * s + px).saturating_sub(p);
                for (r, row) in plane.chunks_mut(wp).enumerate() {
                    let iy = (r * s + py).wrapping_sub(p);
                    if iy >= h {
                        continue;
                    }
                    let line = x.get((ic * h + iy) * w..(ic * h + iy + 1) * w).unwrap_or_default();
                    let src = line.get(ix0..).unwrap_or_default();
                    let dst = row.get_mut(q0..).unwrap_or_default();
                    match s {
                        1 => strided::<S, T, 1>(dst, src),
                        2 => strided::<S, T, 2>(dst, src),
                        3 => strided::<S, T, 3>(dst, src),
                        4 => strided::<S, T, 4>(dst, src),
                        _ => dst.iter_mut().zip(src.iter().step_by(s)).for_each(|(d, &v)| {
                            *d = T::from(v);
                        }),
                    }
                }
            }
        }
    }
}

/// [`fill_phases`] without padding, for stride `N`: each input row once, split into its `N`
/// phase rows (element `q·N + px` to column `q` of phase `px`). The planes are already filled
/// with the pad value.
#[inline(always)]
fn split_rows<S: Copy, T: Copy + From<S>, const N: usize>(
    x: &[S],
    input: Chw,
    grid: &PhaseGrid,
    planes: &mut [T],
) {
    let (c, h, w) = input;
    let (wp, pl) = (grid.width, grid.plane);
    for (i, line) in x.chunks_exact(w.max(1)).take(c * h).enumerate() {
        let (ic, iy) = (i / h.max(1), i % h.max(1));
        let (py, r) = (iy % N, iy / N);
        // Phase (ic, py, px)'s row r starts at `base + px·pl`.
        let base = (ic * N + py) * N * pl + r * wp;
        let (chunks, rest) = line.as_chunks::<N>();
        let Some(region) = planes.get_mut(base..) else { continue };
        for (px, row) in region.chunks_mut(pl).take(N).enumerate() {
            let row = row.get_mut(..wp).unwrap_or_default();
            let (body, tail) = row.split_at_mut(chunks.len().min(wp));
            match px {
                0 => lane::<S, T, N, 0>(body, chunks),
                1 => lane::<S, T, N, 1>(body, chunks),
                2 => lane::<S, T, N, 2>(body, chunks),
                _ => lane::<S, T, N, 3>(body, chunks),
            }
            if let (Some(d), Some(&v)) = (tail.first_mut(), rest.get(px)) {
                *d = T::from(v);
            }
        }
    }
}

/// `dst[q] = chunks[q][PX]` converted (a compile-time lane, so the copy is a fixed shuffle).
#[inline(always)]
fn lane<S: Copy, T: Copy + From<S>, const N: usize, const PX: usize>(
    dst: &mut [T],
    chunks: &[[S; N]],
) {
    if PX >= N {
        return;
    }
    let n = dst.len().min(chunks.len());
    let (d, c) = (dst.as_mut_ptr(), chunks.as_ptr().cast::<S>());
    for q in 0..n {
        #[allow(unsafe_code)]
        // SAFETY: `q < n ≤ dst.len()`, and `q·N + PX < chunks.len()·N` (the flattened chunks)
        // since `q < chunks.len()` and `PX < N`. (With iterators LLVM re-derived both
        // addresses for every element.)
        unsafe {
            *d.add(q) = T::from(*c.add(q * N + PX));
        }
    }
}

/// `dst[j] = src[j·N]` converted, for as many `j` as both hold: a fixed stride over equal
/// lengths, so the copy has no bounds checks.
#[inline(always)]
fn strided<S: Copy, T: Copy + From<S>, const N: usize>(dst: &mut [T], src: &[S]) {
    let (chunks, rest) = src.as_chunks::<N>();
    let n = dst.len().min(chunks.len());
    let (body, tail) = dst.split_at_mut(n);
    for (o, c) in body.iter_mut().zip(chunks) {
        *o = T::from(c[0]);
    }
    if let (Some(o), Some(&v)) = (tail.first_mut(), rest.first()) {
        *o = T::from(v);
    }
}

/// Tap offsets the int8 AVX2 convolution keeps in a table on the stack (x86-64 only; the f32
/// convolution keeps its table in its scratch): enough for every profile (the `paper`
/// encoder's widest filter has 576 taps).
#[cfg(target_arch = "x86_64")]
pub(crate) const TAP_TABLE: usize = 1024;
/// The taps of a convolution over its phase planes, in weight order `(ic, ky, kx)`, with their
/// offsets walked ([`Taps::for_each`]) or read from a table ([`Taps::tabulated`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Taps<'t> {
    pub(crate) c: usize,
    pub(crate) kh: usize,
    pub(crate) kw: usize,
    pub(crate) grid: PhaseGrid,
    /// The offsets, when tabulated (then exactly `len()` of them); else empty.
    pub(crate) table: &'t [u32],
}

impl<'t> Taps<'t> {
    /// The same taps with their offsets written to `buf` and read from there, when they fit it
    /// (and in `u32`); else unchanged.
    pub(crate) fn tabulated(self, buf: &'t mut [u32]) -> Taps<'t> {
        let n = self.len();
        let Some(table) = buf.get_mut(..n) else { return self };
        let mut ok = true;
        self.walk(|k, off| match (table.get_mut(k), u32::try_from(off)) {
            (Some(t), Ok(o)) => *t = o,
            _ => ok = false,
        });
        if ok { Taps { table, ..self } } else { self }
    }

    /// [`Taps::for_each`] over tap pairs `(2j, 2j + 1)`: `f(j, offset₀, offset₁)`; an odd last tap
    /// comes as `(j, offset, offset)`.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(crate) fn for_each_pair(&self, mut f: impl FnMut(usize, usize, usize)) {
        if self.table.len() == self.len() {
            let (pairs, last) = self.table.as_chunks::<2>();
            for (j, &[a, b]) in pairs.iter().enumerate() {
                f(j, a as usize, b as usize);
            }
            if let Some(&a) = last.first() {
                f(pairs.len(), a as usize, a as usize);
            }
            return;
        }
        let mut first = 0;
        self.walk(|k, off| {
            if k % 2 == 0 {
                first = off;
            } else {
                f(k / 2, first, off);
            }
        });
        if self.len() % 2 == 1 {
            f(self.len() / 2, first, first);
        }
    }

    /// Taps per filter, `in·kh·kw`.
    pub(crate) const fn len(&self) -> usize {
        self.c * self.kh * self.kw
    }

    /// Whether filters of these lengths and phase planes of `planes` elements hold everything
    /// the taps read for any block of the span: the precondition of the unchecked kernels.
    #[cfg(target_arch = "x86_64")]
    pub(crate) fn fits<const F: usize>(&self, filters: [usize; F], planes: usize) -> bool {
        let g = self.grid;
        let s = g.stride;
        let reach = self.kh.saturating_sub(1) / s * g.width + self.kw.saturating_sub(1) / s;
        let last_plane = self.c.saturating_mul(s * s).saturating_sub(1);
        filters.iter().all(|&n| n >= self.len())
            && last_plane * g.plane + reach + g.span <= planes
            && g.span.is_multiple_of(CONV_BLOCK)
            && g.plane >= g.span + reach
    }

    /// Calls `f(k, offset)` for every tap `k` in weight order, `offset` being where the tap's
    /// run starts in the phase planes (the run of output position `p` is `offset + p`): from
    /// the table when there is one, else walked.
    #[inline(always)]
    pub(crate) fn for_each(&self, mut f: impl FnMut(usize, usize)) {
        if self.table.len() == self.len() {
            for (k, &o) in self.table.iter().enumerate() {
                f(k, o as usize);
            }
        } else {
            self.walk(f);
        }
    }

    /// The walk behind [`Taps::for_each`]. No division: the phase and the plane shift of `ky`
    /// and `kx` are counted along.
    #[inline(always)]
    fn walk(&self, mut f: impl FnMut(usize, usize)) {
        let (s, wp, pl) = (self.grid.stride, self.grid.width, self.grid.plane);
        // Stepping kx by one moves to the next phase plane (`+pl`) until the phase wraps, which
        // moves back `s − 1` planes and one column on (`+1 − (s − 1)·pl`); likewise for ky with
        // rows (`+wp`).
        let (wrap_x, wrap_y) = ((s - 1) * pl, (s - 1) * s * pl);
        let mut k = 0;
        for ic in 0..self.c {
            let (mut row, mut ry) = (ic * s * s * pl, 0);
            for _ in 0..self.kh {
                let (mut off, mut rx) = (row, 0);
                for _ in 0..self.kw {
                    f(k, off);
                    k += 1;
                    let carry = rx + 1 == s;
                    rx = if carry { 0 } else { rx + 1 };
                    off = if carry { off + 1 - wrap_x } else { off + pl };
                }
                let carry = ry + 1 == s;
                ry = if carry { 0 } else { ry + 1 };
                row = if carry { row + wp - wrap_y } else { row + s * pl };
            }
        }
    }
}

/// The staged outputs of `F` filters: every block of [`CONV_BLOCK`] flattened positions. `avx`:
/// the AVX kernel may run (see [`block`]).
#[inline(always)]
fn run_filters<const F: usize>(
    mut outs: [&mut [f32]; F],
    filters: [(&[f32], &f32); F],
    planes: &[f32],
    taps: &Taps<'_>,
    avx: bool,
) {
    let w = filters.map(|(f, _)| f);
    let b = filters.map(|(_, &b)| b);
    for p0 in (0..taps.grid.span).step_by(CONV_BLOCK) {
        let acc = block(w, b, planes, taps, p0, avx);
        for (o, a) in outs.iter_mut().zip(acc) {
            if let Some(d) = o.get_mut(p0..p0 + CONV_BLOCK) {
                d.copy_from_slice(&a);
            }
        }
    }
}

/// One block: `acc[f][j] = b_f + Σ_k W_f[k] · planes[offset_k + p0 + j]`, `k` ascending.
///
/// `avx` is true only when [`Conv2d::forward`] found AVX2 and checked, with [`Taps::fits`],
/// that filters of `taps.len()` and `planes` hold every run the taps read: the AVX kernel's
/// precondition, checked once per call instead of once per block.
#[inline(always)]
fn block<const F: usize>(
    w: [&[f32]; F],
    b: [f32; F],
    planes: &[f32],
    taps: &Taps<'_>,
    p0: usize,
    avx: bool,
) -> [[f32; CONV_BLOCK]; F] {
    #[cfg(target_arch = "x86_64")]
    if F == 4 && avx {
        let (Ok(w4), Ok(b4)) = (<[&[f32]; 4]>::try_from(&w[..]), <[f32; 4]>::try_from(&b[..]))
        else {
            return [[0.0; CONV_BLOCK]; F];
        };
        #[allow(unsafe_code)]
        // SAFETY: `avx` means the processor and OS support AVX (implied by AVX2) and `fits`
        // held for these filters (each `taps.len()` long, from `chunks_exact`) and `planes`.
        let acc = unsafe { avx::block4(w4, b4, planes, taps, p0) };
        let mut out = [[0.0; CONV_BLOCK]; F];
        out.iter_mut().zip(acc).for_each(|(o, a)| *o = a);
        return out;
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = avx;
    block_portable(w, b, planes, taps, p0)
}

/// The portable block (Cortex-M, x86-64 without AVX); the reference of the AVX one.
#[inline(always)]
pub(crate) fn block_portable<const F: usize>(
    w: [&[f32]; F],
    b: [f32; F],
    planes: &[f32],
    taps: &Taps<'_>,
    p0: usize,
) -> [[f32; CONV_BLOCK]; F] {
    let mut acc = b.map(|b| [b; CONV_BLOCK]);
    taps.for_each(|k, off| {
        let Some(src) = planes.get(off + p0..).and_then(<[f32]>::first_chunk::<CONV_BLOCK>) else {
            return;
        };
        for (a, f) in acc.iter_mut().zip(w) {
            let wk = f.get(k).copied().unwrap_or(0.0);
            for (x, &v) in a.iter_mut().zip(src) {
                *x += wk * v;
            }
        }
    });
    acc
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx {
    use super::{CONV_BLOCK, Taps};
    use core::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_broadcast_ss, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps,
    };

    /// [`super::block_portable`] for 4 filters with 256-bit registers: the same multiplies and
    /// adds per output, in the same order.
    ///
    /// # Safety
    /// AVX must be available, every filter at least `taps.len()` long, and `planes` must hold
    /// every run the taps read from `p0`: `offset + p0 + CONV_BLOCK ≤ planes.len()` for each tap
    /// offset (what [`crate::arch::PhaseGrid`] sizes the planes for; [`super::Conv2d`] checks
    /// it before the call).
    #[allow(unsafe_code)]
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn block4(
        w: [&[f32]; 4],
        b: [f32; 4],
        planes: &[f32],
        taps: &Taps<'_>,
        p0: usize,
    ) -> [[f32; CONV_BLOCK]; 4] {
        let mut acc: [[__m256; 2]; 4] = b.map(|b| [_mm256_set1_ps(b); 2]);
        let base = planes.as_ptr();
        let wp = w.map(<[f32]>::as_ptr);
        taps.for_each(|k, off| {
            // SAFETY: in bounds by this function's contract.
            let (x0, x1) = unsafe {
                let src = base.add(off + p0);
                (_mm256_loadu_ps(src), _mm256_loadu_ps(src.add(8)))
            };
            for (a, f) in acc.iter_mut().zip(wp) {
                // SAFETY: `k < taps.len()` ≤ the filter's length, by this function's contract.
                let wk = unsafe { _mm256_broadcast_ss(&*f.add(k)) };
                a[0] = _mm256_add_ps(a[0], _mm256_mul_ps(wk, x0));
                a[1] = _mm256_add_ps(a[1], _mm256_mul_ps(wk, x1));
            }
        });
        acc.map(bytemuck::cast)
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    /// The AVX block (where the CPU has it) and the portable one give the same bits.
    #[test]
    fn avx_and_portable_blocks_are_bit_identical() {
        if crate::cpu::skip_test(
            crate::cpu::Level::Avx2,
            concat!(module_path!(), "::avx_and_portable_blocks_are_bit_identical"),
        ) {
            return;
        }
        let mut seed = 0x2468_ace1u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed as f32 / u32::MAX as f32 - 0.5) * 3.0
        };
        let spec = ConvSpec { out_channels: 4, kernel_h: 3, kernel_w: 5, stride: 2, padding: 1 };
        let input = (3, 11, 17);
        let grid = spec.phases(input);
        let taps = Taps { c: 3, kh: 3, kw: 5, grid, table: &[] };
        let mut table = [0u32; 64];
        let tabled = taps.tabulated(&mut table);
        assert_eq!(tabled.table.len(), 45);
        let planes: [f32; 4096] = core::array::from_fn(|_| next());
        let w: [[f32; 45]; 4] = core::array::from_fn(|_| core::array::from_fn(|_| next()));
        let b: [f32; 4] = core::array::from_fn(|_| next());
        assert!(grid.planes * grid.plane <= planes.len());
        for p0 in (0..grid.span).step_by(CONV_BLOCK) {
            let wr = [&w[0][..], &w[1][..], &w[2][..], &w[3][..]];
            assert!(taps.fits([45; 4], planes.len()));
            #[allow(unsafe_code)]
            // SAFETY: AVX2 (hence AVX) detected above; `fits` checked the bounds.
            let fast = unsafe { avx::block4(wr, b, &planes, &taps, p0) };
            let slow = block_portable(wr, b, &planes, &taps, p0);
            #[allow(unsafe_code)]
            // SAFETY: as above.
            let from_table = unsafe { avx::block4(wr, b, &planes, &tabled, p0) };
            assert_eq!(from_table.map(|r| r.map(f32::to_bits)), slow.map(|r| r.map(f32::to_bits)));
            assert_eq!(fast.map(|r| r.map(f32::to_bits)), slow.map(|r| r.map(f32::to_bits)));
        }
    }
}

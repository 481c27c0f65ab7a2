//! 2-D convolution (cross-correlation, PyTorch semantics) on CHW tensors.

use super::{ShapeError, check};
use crate::arch::{CONV_BLOCK, Chw, ConvSpec, PhaseGrid};
use crate::kernels::{Kernels, portable};
use crate::phase::{Taps, fill_phases, keep_valid};

/// A 2-D convolution with equal stride and zero padding on both axes, `H ≠ W` allowed.
///
/// Implementation (no im2col): the padded input is split into stride-phase planes
/// ([`PhaseGrid`]), in which every kernel tap reads one contiguous run over the output pixels.
/// Each output is `b + Σ_k W[oc, k] · x_k` accumulated in the reference order (bias, then taps
/// in weight order), vectorised across [`CONV_BLOCK`] output pixels and several filters at a
/// time — 4 filters with AVX2 where the [`Kernels`] allow it, 2 otherwise. The optimised and the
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

    /// `y = conv(x) + b` with the widest of `kernels` (the same bits with any).
    ///
    /// # Shapes
    /// `x: [in, h, w]`, `y: [out, h', w']`, `scratch: ≥ scratch_len()`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(
        &self,
        kernels: Kernels,
        x: &[f32],
        y: &mut [f32],
        scratch: &mut [f32],
    ) -> Result<(), ShapeError> {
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
        let layout = g.planes.saturating_mul(g.plane).saturating_add(co.saturating_mul(g.span));
        let short = ShapeError { what: "conv scratch layout", expected: layout, found: n };
        let (planes, rest) = scratch.split_at_mut_checked(g.planes * g.plane).ok_or(short)?;
        let (staging, table) = rest.split_at_mut_checked(co * g.span).ok_or(short)?;
        fill_phases(x, self.input, &self.spec, &g, planes, 0.0);
        let planes: &[f32] = planes;
        let taps = Taps { c, kh: self.spec.kernel_h, kw: self.spec.kernel_w, grid: g, table: &[] };
        let taps = taps.tabulated(bytemuck::cast_slice_mut(table));

        // Filters in groups (4 with AVX, else 2), then one at a time. The AVX kernel reads
        // unchecked, so its bounds are checked here, once per call.
        let k_len = taps.len();
        #[cfg(target_arch = "x86_64")]
        let avx = kernels.avx2() && taps.fits([k_len; 4], planes.len());
        #[cfg(not(target_arch = "x86_64"))]
        let avx = {
            let _ = kernels;
            false
        };
        let group = if avx { 4 } else { 2 };
        let mut outs = staging.chunks_exact_mut(g.span);
        let mut filters = self.weight.chunks_exact(k_len.max(1)).zip(self.bias);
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
        // SAFETY: `avx` means the kernels allow AVX2 (so the processor and OS support AVX)
        // and `fits` held for these filters (each `taps.len()` long, from `chunks_exact`) and
        // `planes`.
        let acc = unsafe { crate::kernels::x86::avx2::conv_block4_f32(w4, b4, planes, taps, p0) };
        let mut out = [[0.0; CONV_BLOCK]; F];
        out.iter_mut().zip(acc).for_each(|(o, a)| *o = a);
        return out;
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = avx;
    portable::conv_block(w, b, planes, taps, p0)
}

#[cfg(all(test, target_arch = "x86_64"))]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::kernels::x86::avx2;

    /// The AVX block (where the CPU has it) and the portable one give the same bits.
    #[test]
    fn avx_and_portable_blocks_are_bit_identical() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx2,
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
            let fast = unsafe { avx2::conv_block4_f32(wr, b, &planes, &taps, p0) };
            let slow = portable::conv_block(wr, b, &planes, &taps, p0);
            #[allow(unsafe_code)]
            // SAFETY: as above.
            let from_table = unsafe { avx2::conv_block4_f32(wr, b, &planes, &tabled, p0) };
            assert_eq!(from_table.map(|r| r.map(f32::to_bits)), slow.map(|r| r.map(f32::to_bits)));
            assert_eq!(fast.map(|r| r.map(f32::to_bits)), slow.map(|r| r.map(f32::to_bits)));
        }
    }
}

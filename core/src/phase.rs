//! Stride-phase planes: how both convolutions (f32 [`crate::nn::Conv2d`], int8 on x86-64
//! [`crate::qnn::QConv2d`]) lay a padded CHW input out so that every kernel tap reads one
//! contiguous run over the output pixels ([`PhaseGrid`] sizes them), and the walk of the taps'
//! offsets in those planes ([`Taps`]).

#[cfg(target_arch = "x86_64")]
use crate::arch::CONV_BLOCK;
use crate::arch::{Chw, ConvSpec, PhaseGrid};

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
    // `.max(1)` on sizes the guard above has shown non-zero: the compiler cannot see through the
    // products, and would keep `chunks_exact`'s zero-size panic in the control tick.
    for (yrow, srow) in
        y.chunks_exact_mut((ho * wo).max(1)).zip(staging.chunks_exact(grid.span.max(1)))
    {
        for (yline, sline) in yrow.chunks_exact_mut(wo.max(1)).zip(srow.chunks(grid.width.max(1))) {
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

//! The x86-64 kernels: SSE2 (the baseline every x86-64 processor has), AVX2 and AVX-512 with
//! VNNI and VBMI (run where a [`Kernels`](super::Kernels) allows them).

pub(crate) mod avx2;
pub(crate) mod avx512;
#[cfg(target_feature = "sse2")]
pub(crate) mod sse;

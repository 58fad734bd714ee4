//! The one place in the core that may use `unsafe`: the FPU's square root on hard-float ARM.
//!
//! `vsqrt.f32` is the IEEE 754 square root, correctly rounded like `libm::sqrtf`, so the
//! firmware and the host compute the same bits; with its register moves it costs 4
//! instructions on a Cortex-M4F where `libm::sqrtf` in software costs about 64 (BENCHMARKS.md, firmware). Stable Rust has no
//! `f32::sqrt` in `core`, hence the one instruction of inline assembly. Everywhere else (and on
//! every other target) the crate stays `forbid(unsafe_code)`.
#![allow(unsafe_code)]

/// `√x`, IEEE 754 (NaN below zero): `vsqrt.f32` on `s0`, declared clobbered, with the moves
/// from and to a core register (4 instructions: this stable Rust names no FPU feature for this
/// target, so single-precision registers cannot be asm operands, but one can be named as
/// clobbered; saving `s0` by `vpush`/`vpop` instead cost two more per root).
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
#[inline(always)]
pub(crate) fn sqrt(x: f32) -> f32 {
    let root: u32;
    // SAFETY: `s0` is declared clobbered, so the compiler keeps nothing in it (or in `d0`)
    // across the instructions; they touch no memory and no stack; every eabihf target has the
    // VFP unit `vsqrt.f32` needs. The condition flags are not touched.
    unsafe {
        core::arch::asm!(
            "vmov s0, {x}",
            "vsqrt.f32 s0, s0",
            "vmov {root}, s0",
            x = in(reg) x.to_bits(),
            root = lateout(reg) root,
            out("s0") _,
            options(pure, nomem, nostack, preserves_flags)
        );
    }
    f32::from_bits(root)
}

/// `√x` through `libm` where there is no FPU instruction to use.
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline(always)]
pub(crate) fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

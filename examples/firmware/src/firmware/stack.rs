//! Stack high-water mark: paint the free stack with a pattern, run, then find the lowest word
//! that was overwritten.
//!
//! cortex-m-rt puts the stack at the top of RAM (`_stack_start`), growing down to the end of the
//! static data (`_stack_end`). Nothing else writes there: no heap, no interrupts enabled.
use core::ptr::{addr_of, read_volatile, write_volatile};

const PAINT: u32 = 0xC0DE_5AFE;
/// Words just below the current stack pointer left unpainted (the painting code's own spills).
const MARGIN: usize = 64;

extern "C" {
    static _stack_start: u32;
    static _stack_end: u32;
}

fn bounds() -> (usize, usize) {
    // Only the addresses of the linker symbols are taken, never their contents.
    (
        addr_of!(_stack_end) as usize,
        addr_of!(_stack_start) as usize,
    )
}

/// Paints the stack below the caller's frame; returns the stack pointer it painted below (for
/// [`used_below`]).
#[inline(never)]
pub fn paint() -> usize {
    let (bottom, _) = bounds();
    let sp = cortex_m::register::msp::read() as usize;
    let mut p = bottom;
    while p + 4 <= sp - MARGIN {
        // SAFETY: [bottom, sp − MARGIN) is free stack: below every live frame, above the statics.
        unsafe { write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
    sp
}

fn lowest_touched() -> usize {
    let (bottom, top) = bounds();
    let mut p = bottom;
    // SAFETY: reads within the stack region only.
    while p < top && unsafe { read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    p
}

/// Bytes of stack used since the last [`paint`] (from the top of the stack: the whole depth,
/// including `main`'s own frame).
#[inline(never)]
pub fn high_water() -> usize {
    bounds().1 - lowest_touched()
}

/// Bytes of stack used below `sp` (as returned by [`paint`]) since that paint: the depth of what
/// the caller called, without the caller's own frame.
#[inline(never)]
#[cfg_attr(not(feature = "measure"), allow(dead_code))]
pub fn used_below(sp: usize) -> usize {
    sp.saturating_sub(lowest_touched())
}

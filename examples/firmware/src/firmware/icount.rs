//! Instruction counting under QEMU's `-icount shift=0`.
//!
//! With `-icount shift=0` QEMU advances its virtual clock by exactly 1 ns per guest instruction,
//! and every timer of the board runs on that clock. SysTick, clocked from the core clock (25 MHz on
//! MPS2), therefore ticks once every 40 instructions. (QEMU does not model the DWT cycle counter:
//! `CYCCNT` reads zero even when enabled.) [`Counter::calibrate`] measures the ratio instead of assuming it: it times
//! loops of exactly 2 instructions per iteration (`subs`; `bne`) of two lengths and divides the
//! difference in instructions by the difference in ticks.
//!
//! A stage is measured as the ticks of N calls over the log minus the ticks of the same loop with
//! the call replaced by `black_box` of its inputs (decoding a record from flash, loop control),
//! times instructions per tick, divided by N. Each reading is ±1 tick, so a per-call figure is good
//! to ±2 ticks / N (printed as `resolution`).
//!
//! SysTick's counter is 24 bits: 2²⁴ ticks are 671 M instructions, less than ten calibration
//! solves. Its interrupt counts the wraps, which extends the counter to 56 bits; the handler costs
//! a few instructions once every 671 M.
use core::sync::atomic::{compiler_fence, AtomicU32, Ordering};

use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::exception;

/// SysTick wraps since [`Counter::new`].
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick's counter is 24 bits wide.
const MASK: u32 = 0x00FF_FFFF;

/// The SysTick-based instruction counter.
pub struct Counter {
    _syst: SYST,
    instructions_per_tick: u32,
}

/// What [`Counter::calibrate`] found.
pub struct Calibration {
    /// Guest instructions per SysTick tick (40 on MPS2 at 25 MHz with `-icount shift=0`).
    pub instructions_per_tick: u32,
}

impl Counter {
    /// Starts SysTick free-running from the core clock, its interrupt counting the wraps.
    pub fn new(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(MASK);
        syst.clear_current();
        syst.enable_counter();
        // The counter reads 0 until its first tick loads the reload value; only then does
        // `now()` (which reads 0 as the end of a period) count from zero.
        while SYST::get_current() == 0 {}
        syst.enable_interrupt();
        WRAPS.store(0, Ordering::Relaxed);
        Counter {
            _syst: syst,
            instructions_per_tick: 0,
        }
    }

    /// Ticks since [`Counter::new`] (SysTick counts down from `MASK`; the wraps give the rest).
    #[inline(always)]
    fn now() -> u64 {
        loop {
            let wraps = WRAPS.load(Ordering::Relaxed);
            let current = SYST::get_current();
            // A wrap between the two reads (its interrupt taken at once) shows as a new count.
            if WRAPS.load(Ordering::Relaxed) == wraps {
                return ((wraps as u64) << 24) + (MASK - current) as u64;
            }
        }
    }

    /// SysTick ticks that `f` took.
    #[inline(always)]
    pub fn ticks(&self, f: impl FnOnce()) -> u64 {
        let start = Self::now();
        compiler_fence(Ordering::SeqCst);
        f();
        compiler_fence(Ordering::SeqCst);
        Self::now() - start
    }

    /// Instructions per tick, from two loops of known length. `None` if SysTick does not move.
    pub fn calibrate(&mut self) -> Option<Calibration> {
        const SHORT: u32 = 100_000;
        const LONG: u32 = 300_000;
        let short = self.ticks(|| spin(SHORT));
        let long = self.ticks(|| spin(LONG));
        let diff = long.checked_sub(short).filter(|&d| d > 0)?;
        let instructions = 2 * (LONG - SHORT) as u64;
        self.instructions_per_tick = ((instructions + diff / 2) / diff) as u32;
        Some(Calibration {
            instructions_per_tick: self.instructions_per_tick,
        })
    }

    /// Guest instructions per tick (after [`Counter::calibrate`]).
    pub fn instructions_per_tick(&self) -> u32 {
        self.instructions_per_tick
    }
}

/// Exactly `2 n` instructions (plus the call): `n` iterations of `subs`, `bne`.
#[inline(never)]
pub fn spin(n: u32) {
    // SAFETY: a register-only countdown loop. It is *not* marked `nomem`: that would let the
    // compiler move it across the (volatile) SysTick reads that time it.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) n => _,
            options(nostack),
        );
    }
}

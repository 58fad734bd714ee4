//! Instruction counting under QEMU's `-icount shift=0`.
//!
//! With `-icount shift=0` QEMU advances its virtual clock by exactly 1 ns per guest instruction,
//! and every timer of the board runs on that clock. SysTick, clocked from the core clock (25 MHz on
//! MPS2), therefore ticks once every 40 instructions. (QEMU does not model the DWT cycle counter:
//! `CYCCNT` reads zero.) [`Counter::calibrate`] measures the ratio instead of assuming it: it times
//! loops of exactly 2 instructions per iteration (`subs`; `bne`) of two lengths and divides the
//! difference in instructions by the difference in ticks.
//!
//! A stage is measured as the ticks of N calls over the log minus the ticks of the same loop with
//! the call replaced by `black_box` of its inputs (decoding a record from flash, loop control),
//! times instructions per tick, divided by N. Each reading is ±1 tick, so a per-call figure is good
//! to ±2 ticks / N (printed as `resolution`).
use cortex_m::peripheral::{syst::SystClkSource, SYST};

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
    /// Starts SysTick free-running from the core clock, with no interrupt.
    pub fn new(mut syst: SYST) -> Self {
        syst.disable_interrupt();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(MASK);
        syst.clear_current();
        syst.enable_counter();
        Counter {
            _syst: syst,
            instructions_per_tick: 0,
        }
    }

    /// SysTick ticks that `f` took (SysTick counts down; one wrap at most, i.e. < 2²⁴ ticks).
    #[inline(always)]
    pub fn ticks(&self, f: impl FnOnce()) -> u32 {
        let start = SYST::get_current();
        f();
        let end = SYST::get_current();
        start.wrapping_sub(end) & MASK
    }

    /// Instructions per tick, from two loops of known length. `None` if SysTick does not move.
    pub fn calibrate(&mut self) -> Option<Calibration> {
        const SHORT: u32 = 100_000;
        const LONG: u32 = 300_000;
        let short = self.ticks(|| spin(SHORT));
        let long = self.ticks(|| spin(LONG));
        let diff = long.checked_sub(short).filter(|&d| d > 0)?;
        let instructions = 2 * (LONG - SHORT);
        self.instructions_per_tick = (instructions + diff / 2) / diff;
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
    // SAFETY: a register-only countdown loop; touches no memory and no stack.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

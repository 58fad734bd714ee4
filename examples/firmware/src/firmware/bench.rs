//! Per-stage measurements: instructions per call (see [`super::icount`]) and peak stack.
use core::fmt::Write;
use core::hint::black_box;

use cortex_m_semihosting::hio::HostStream;
use ecompass_core::tilt::tilt_compensated_heading;
use ecompass_firmware::log::{Log, Record};

use super::icount::{spin, Counter};
use super::stack;

/// One stage's figures.
struct Figures {
    calls: u32,
    stage_ticks: u32,
    null_ticks: u32,
    stack: usize,
}

/// Times `stage` once per record against the same loop running `null` (which must touch the
/// same inputs through `black_box`), with the stack painted.
fn measure<I: Iterator<Item = Record>>(
    counter: &Counter,
    records: impl Fn() -> I,
    mut null: impl FnMut(&Record),
    mut stage: impl FnMut(&Record),
) -> Figures {
    let mut calls = 0;
    let null_ticks = counter.ticks(|| {
        for r in records() {
            null(&r);
        }
    });
    stack::paint();
    let stage_ticks = counter.ticks(|| {
        for r in records() {
            stage(&r);
            calls += 1;
        }
    });
    Figures {
        calls,
        stage_ticks,
        null_ticks,
        stack: stack::high_water(),
    }
}

fn print(out: &mut HostStream, counter: &Counter, name: &str, f: &Figures) {
    let per_tick = counter.instructions_per_tick() as u64;
    let calls = f.calls.max(1) as u64;
    let net = (f.stage_ticks as i64 - f.null_ticks as i64) * per_tick as i64;
    let per_call_x100 = net * 100 / calls as i64;
    let overhead_x100 = f.null_ticks as u64 * per_tick * 100 / calls;
    let resolution_x100 = 2 * per_tick * 100 / calls;
    let _ = writeln!(
        out,
        "@ icount {name} calls {} instructions_per_call {}.{:02} loop_overhead_per_call {}.{:02} resolution {}.{:02}",
        f.calls,
        per_call_x100 / 100,
        (per_call_x100 % 100).abs(),
        overhead_x100 / 100,
        overhead_x100 % 100,
        resolution_x100 / 100,
        resolution_x100 % 100,
    );
    let _ = writeln!(out, "@ stack {name} {}", f.stack);
}

/// Measures every stage; returns the largest stack high-water mark seen.
pub fn run_all(log: &Log<'_>, counter: &mut Counter, out: &mut HostStream) -> usize {
    let mut peak = 0;

    // A check of the method itself: a known 200-instruction loop (plus `bl`, `bx lr` and the
    // loop counter's move) must measure ~203.
    let reference = measure(
        counter,
        || log.run(),
        |_| {
            black_box(100u32);
        },
        |_| spin(black_box(100)),
    );
    print(out, counter, "reference_spin_100", &reference);

    let raw = measure(
        counter,
        || log.run(),
        |r| {
            black_box(r.acc);
            black_box(r.mag);
        },
        |r| {
            black_box(tilt_compensated_heading(black_box(r.acc), black_box(r.mag)));
        },
    );
    print(out, counter, "tilt_compensated_heading", &raw);
    peak = peak.max(raw.stack);

    peak
}

//! Per-stage measurements: instructions per call (see [`super::icount`]) and stack per call.
use core::fmt::Write;
use core::hint::black_box;

use cortex_m_semihosting::hio::HostStream;
use ecompass_core::calibration::{MagCalibration, MagCalibrator, MagModel};
use ecompass_core::ecompass::ECompass;
use ecompass_core::fusion::{Ekf, Ukf};
use ecompass_core::tilt::tilt_compensated_heading;
use ecompass_firmware::log::{Log, Record};
use ecompass_firmware::pipeline;

use super::icount::{spin, Counter};
use super::stack;

/// Calls per stage when profiling one stage (`ECOMPASS_FIRMWARE_ONLY`): a trace of every
/// translation block executed is large.
const LIMIT: usize = if option_env!("ECOMPASS_FIRMWARE_ONLY").is_some() {
    100
} else {
    usize::MAX
};

/// Calls whose single-call times give the median.
const MEDIAN_OF: usize = 1000;

/// One stage's figures.
struct Figures {
    calls: u32,
    /// Ticks of all calls in one loop.
    stage_ticks: u64,
    /// Ticks of the same loop without the call.
    null_ticks: u64,
    /// Ticks of the slowest single call.
    max_call_ticks: u64,
    /// Ticks of the median single call (of the first [`MEDIAN_OF`]).
    median_call_ticks: u64,
    /// Stack used below the measuring loop by the calls, bytes.
    stack: usize,
}

/// Times `stage` once per record of `records` (on a state fresh from `init`) against the same
/// loop running `null`, which must touch the same inputs through `black_box`; then times every
/// call on its own (another fresh state) for the slowest one; and measures the stack the calls
/// use.
fn measure<S, I: Iterator<Item = Record>>(
    counter: &Counter,
    records: impl Fn() -> I,
    init: impl Fn() -> S,
    null: impl Fn(&mut S, &Record),
    stage: impl Fn(&mut S, &Record),
) -> Figures {
    let mut state = init();
    let null_ticks = counter.ticks(|| {
        for r in records().take(LIMIT) {
            null(&mut state, &r);
        }
    });
    let mut state = init();
    let mut calls = 0;
    let sp = stack::paint();
    let stage_ticks = counter.ticks(|| {
        for r in records().take(LIMIT) {
            stage(&mut state, &r);
            calls += 1;
        }
    });
    let stack = stack::used_below(sp);
    let mut state = init();
    let mut max_call_ticks = 0;
    let mut single = [0u32; MEDIAN_OF];
    let mut n = 0;
    for r in records().take(LIMIT) {
        let t = counter.ticks(|| stage(&mut state, &r));
        max_call_ticks = max_call_ticks.max(t);
        if n < MEDIAN_OF {
            single[n] = t.min(u32::MAX as u64) as u32;
            n += 1;
        }
    }
    single[..n].sort_unstable();
    let median_call_ticks = if n == 0 { 0 } else { single[n / 2] as u64 };
    Figures {
        calls,
        stage_ticks,
        null_ticks,
        max_call_ticks,
        median_call_ticks,
        stack,
    }
}

/// `x100` as a decimal with two places.
struct Hundredths(i64);

impl core::fmt::Display for Hundredths {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let sign = if self.0 < 0 { "-" } else { "" };
        let a = self.0.unsigned_abs();
        write!(f, "{sign}{}.{:02}", a / 100, a % 100)
    }
}

fn print(out: &mut HostStream, counter: &Counter, name: &str, f: &Figures) {
    let per_tick = counter.instructions_per_tick() as i64;
    let calls = f.calls.max(1) as i64;
    let net = (f.stage_ticks as i64 - f.null_ticks as i64) * per_tick;
    let _ = writeln!(
        out,
        "@ icount {name} calls {} instructions_per_call {} loop_overhead_per_call {} resolution {} median_single_call {} max_single_call {} stack_per_call {}",
        f.calls,
        Hundredths(net * 100 / calls),
        Hundredths(f.null_ticks as i64 * per_tick * 100 / calls),
        Hundredths(2 * per_tick * 100 / calls),
        f.median_call_ticks as i64 * per_tick,
        f.max_call_ticks as i64 * per_tick,
        f.stack,
    );
}

/// Stages to measure: all, or only the one named at build time by `ECOMPASS_FIRMWARE_ONLY`
/// (for profiling one stage with QEMU's `-d exec`; see `scripts/profile.py`).
fn wanted(name: &str) -> bool {
    match option_env!("ECOMPASS_FIRMWARE_ONLY") {
        Some(only) if only == name => {
            profile_start();
            true
        }
        Some(_) => false,
        None => true,
    }
}

/// The profiler counts from the first call of this function on.
#[inline(never)]
fn profile_start() {
    black_box(());
}

/// Measures every stage (out of line, so that its states stay off `main`'s frame).
#[inline(never)]
pub fn run_all(log: &Log<'_>, counter: &Counter, out: &mut HostStream) {
    let _ = writeln!(
        out,
        "@ size MagCalibrator {} MagCalibration {} ECompass {} Ekf {} Ukf {}",
        size_of::<MagCalibrator>(),
        size_of::<MagCalibration>(),
        size_of::<ECompass>(),
        size_of::<Ekf>(),
        size_of::<Ukf>(),
    );

    // A check of the method itself: a known 200-instruction loop (plus `movs`, `bl`, `bx lr`)
    // must measure 203, give or take the few instructions by which the compiler's code for the
    // two loops differs (206 today): the systematic uncertainty of every figure.
    if wanted("reference_spin_100") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, _| {
                black_box(100u32);
            },
            |_, _| spin(black_box(100)),
        );
        print(out, counter, "reference_spin_100", &f);
    }

    // The maths library's cost on this core: libm 0.2 has no Arm-specific code, so `sqrtf` is
    // software (the FPU's `vsqrt.f32` is one instruction), and its `sinf`/`cosf`/`atan2f`
    // kernels work in f64, which the single-precision FPU leaves to software too.
    if wanted("libm.sqrtf") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, r| {
                black_box(r.acc.x);
            },
            |_, r| {
                black_box(libm::sqrtf(black_box(r.acc.x.abs())));
            },
        );
        print(out, counter, "libm.sqrtf", &f);
    }
    if wanted("vsqrt.f32") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, r| {
                black_box(r.acc.x);
            },
            |_, r| {
                black_box(vsqrt(black_box(r.acc.x.abs())));
            },
        );
        print(out, counter, "vsqrt.f32", &f);
    }
    if wanted("libm.atan2f") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, r| {
                black_box(r.mag.x);
                black_box(r.mag.y);
            },
            |_, r| {
                black_box(libm::atan2f(black_box(r.mag.y), black_box(r.mag.x)));
            },
        );
        print(out, counter, "libm.atan2f", &f);
    }
    if wanted("libm.sinf") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, r| {
                black_box(r.gyr.x);
            },
            |_, r| {
                black_box(libm::sinf(black_box(r.gyr.x)));
            },
        );
        print(out, counter, "libm.sinf", &f);
    }

    // Streaming calibration: one sample in.
    let settings = pipeline::calibration_settings(log);
    if wanted("calibration.add") {
        let f = measure(
            counter,
            || log.calibration(),
            || MagCalibrator::new(settings),
            |c, r| {
                black_box(c);
                black_box(r.mag);
            },
            |c, r| {
                let _ = black_box(c.add(black_box(r.mag)));
            },
        );
        print(out, counter, "calibration.add", &f);
    }

    // The fit on the full store (10 solves of the same calibrator).
    let mut filled = MagCalibrator::new(settings);
    for r in log.calibration() {
        let _ = filled.add(r.mag);
    }
    if wanted("calibration.solve") {
        let f = measure(
            counter,
            || log.calibration().take(10),
            || &filled,
            |c, _| {
                black_box(c);
            },
            |c, _| {
                let _ = black_box(black_box(&**c).solve(MagModel::Auto));
            },
        );
        print(out, counter, "calibration.solve", &f);
    }
    let cal = filled.solve(MagModel::Auto).unwrap_or_default();

    // Applying the calibration to one sample.
    if wanted("calibration.apply") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, r| {
                black_box(r.mag);
            },
            |_, r| {
                black_box(black_box(&cal).apply(black_box(r.mag)));
            },
        );
        print(out, counter, "calibration.apply", &f);
    }

    if wanted("tilt_compensated_heading") {
        let f = measure(
            counter,
            || log.run(),
            || (),
            |_, r| {
                black_box(r.acc);
                black_box(cal.apply(r.mag));
            },
            |_, r| {
                let _ = black_box(tilt_compensated_heading(
                    black_box(r.acc),
                    black_box(cal.apply(r.mag)),
                ));
            },
        );
        print(out, counter, "tilt_compensated_heading", &f);
    }

    let ecompass_settings = pipeline::ecompass_settings(log);
    if wanted("ecompass.update") {
        let f = measure(
            counter,
            || log.run(),
            || ECompass::new(ecompass_settings),
            |c, r| {
                black_box(c);
                black_box(r.acc);
                black_box(cal.apply(r.mag));
            },
            |c, r| {
                let _ = black_box(c.update(black_box(r.acc), black_box(cal.apply(r.mag))));
            },
        );
        print(out, counter, "ecompass.update", &f);
    }

    let fusion_settings = pipeline::fusion_settings(log);
    if wanted("ekf.update_9d") {
        let f = measure(
            counter,
            || log.run(),
            || Ekf::new(fusion_settings),
            |e, r| {
                black_box(e);
                black_box(r.gyr);
                black_box(r.acc);
                black_box(cal.apply(r.mag));
            },
            |e, r| {
                let _ = black_box(e.update(
                    black_box(r.gyr),
                    black_box(r.acc),
                    Some(black_box(cal.apply(r.mag))),
                ));
            },
        );
        print(out, counter, "ekf.update_9d", &f);
    }

    if wanted("ukf.update_9d") {
        let f = measure(
            counter,
            || log.run(),
            || Ukf::new(fusion_settings),
            |u, r| {
                black_box(u);
                black_box(r.gyr);
                black_box(r.acc);
                black_box(cal.apply(r.mag));
            },
            |u, r| {
                let _ = black_box(u.update(
                    black_box(r.gyr),
                    black_box(r.acc),
                    Some(black_box(cal.apply(r.mag))),
                ));
            },
        );
        print(out, counter, "ukf.update_9d", &f);
    }
}

/// The FPU's square root, for comparison with `libm::sqrtf`: `vsqrt.f32` plus the moves between
/// core and FPU registers, `s0` declared clobbered (Rust's `sreg` operands need a `vfp2` feature
/// name that this target does not list), as `ecompass_core`'s own: 4 instructions.
#[inline(always)]
fn vsqrt(x: f32) -> f32 {
    let y: u32;
    // SAFETY: FPU instructions on a register declared clobbered (the target has the FPv4-SP FPU).
    unsafe {
        core::arch::asm!(
            "vmov s0, {x}",
            "vsqrt.f32 s0, s0",
            "vmov {y}, s0",
            x = in(reg) x.to_bits(),
            y = lateout(reg) y,
            out("s0") _,
            options(pure, nomem, nostack),
        );
    }
    f32::from_bits(y)
}

//! The firmware proper: entry point, semihosting output, exit status, fault and panic handlers.
#[cfg(feature = "measure")]
mod bench;
#[cfg(feature = "measure")]
mod icount;
mod stack;

use core::fmt::Write;
use core::panic::PanicInfo;

use ecompass_firmware::report::{write_hex, write_u32};

use cortex_m_rt::{entry, exception, ExceptionFrame};
use cortex_m_semihosting::{debug, hio};
use ecompass_firmware::{log::Log, pipeline, report};

/// Prints the pipeline's results to the host's stdout.
struct Printer<'a>(&'a mut hio::HostStream);

impl pipeline::Sink for Printer<'_> {
    fn value(&mut self, name: &'static str, index: Option<u32>, value: f32) {
        // A failed semihosting write cannot be reported anywhere; the host test sees the gap.
        let _ = report::write_value(self.0, name, index, value);
    }
}

#[entry]
fn main() -> ! {
    let status = match hio::hstdout() {
        Ok(mut out) => run(&mut out),
        Err(()) => debug::EXIT_FAILURE,
    };
    debug::exit(status);
    #[allow(clippy::empty_loop)]
    loop {}
}

fn run(out: &mut hio::HostStream) -> debug::ExitStatus {
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        let _ = out.write_str("# FAIL: core peripherals already taken\n");
        return debug::EXIT_FAILURE;
    };
    let log = match Log::embedded() {
        Ok(log) => log,
        Err(e) => {
            let _ = out.write_str("# FAIL: the embedded log is unreadable: ");
            let _ = e.write_to(out);
            let _ = out.write_str("\n");
            return debug::EXIT_FAILURE;
        }
    };
    // Printed piece by piece without `write!`: see `ecompass_firmware::report`.
    let _ = out.write_str(concat!(
        "# ecompass firmware ",
        env!("CARGO_PKG_VERSION"),
        " on a Cortex-M4F (thumbv7em-none-eabihf), log checksum "
    ));
    let _ = write_hex(out, log.checksum());
    let _ = out.write_str("\n# log: ");
    let _ = write_u32(out, log.header.calibration_samples);
    let _ = out.write_str(" calibration + ");
    let _ = write_u32(out, log.header.run_samples);
    let _ = out.write_str(" run samples at ");
    let _ = write_u32(out, log.header.sample_rate as u32);
    let _ = out.write_str(" Hz\n");

    // The results, with the stack painted: this pass is the firmware proper (each stage's state
    // on the stack while it runs, results printed as they come), so its high-water mark, from
    // the top of the stack, is the peak stack the image needs.
    let _ = stack::paint();
    let result = if option_env!("ECOMPASS_FIRMWARE_ONLY").is_some() {
        Ok(()) // profiling one stage: its measurement alone
    } else {
        run_pipeline(&log, out)
    };
    let pipeline_stack = stack::high_water();
    let _ = out.write_str("@ stack peak ");
    let _ = write_u32(out, pipeline_stack as u32);
    let _ = out.write_str("\n");
    if let Err(e) = result {
        let _ = out.write_str("# FAIL: ");
        let _ = e.write_to(out);
        let _ = out.write_str("\n");
        return debug::EXIT_FAILURE;
    }

    #[cfg(feature = "measure")]
    if let Err(status) = measure(&log, peripherals.SYST, out) {
        return status;
    }
    #[cfg(not(feature = "measure"))]
    let _ = peripherals;
    let _ = out.write_str("# done\n");
    debug::EXIT_SUCCESS
}

/// Instructions per call and stack per call of every stage.
#[cfg(feature = "measure")]
fn measure(
    log: &Log<'_>,
    syst: cortex_m::peripheral::SYST,
    out: &mut hio::HostStream,
) -> Result<(), debug::ExitStatus> {
    let mut counter = icount::Counter::new(syst);
    let Some(counter_check) = counter.calibrate() else {
        let _ = writeln!(
            out,
            "# FAIL: SysTick does not count (is QEMU run with -icount?)"
        );
        return Err(debug::EXIT_FAILURE);
    };
    let _ = writeln!(
        out,
        "@ clock instructions_per_tick {}",
        counter_check.instructions_per_tick
    );
    bench::run_all(log, &counter, out);
    Ok(())
}

/// The pipeline pass, out of line: `main`'s own frame holds only what `main` needs.
#[inline(never)]
fn run_pipeline(log: &Log<'_>, out: &mut hio::HostStream) -> Result<(), pipeline::PipelineError> {
    pipeline::run(log, &mut Printer(out))
}

/// Reports where the panic happened, not its message: formatting arbitrary messages would link
/// `core::fmt` (its machinery, `Debug`'s escaping and Unicode tables: several KiB of flash) that
/// nothing else needs. The library never panics on input; a panic here is a bug, and its
/// location is enough to find it.
#[panic_handler]
fn panic(info: &PanicInfo) -> ! {
    if let Ok(mut out) = hio::hstdout() {
        let _ = out.write_str("# FAIL: panic");
        if let Some(at) = info.location() {
            let _ = out.write_str(" at ");
            let _ = out.write_str(at.file());
            let _ = out.write_str(":");
            let _ = write_u32(&mut out, at.line());
        }
        let _ = out.write_str("\n");
    }
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    if let Ok(mut out) = hio::hstdout() {
        let _ = out.write_str("# FAIL: hard fault at pc ");
        let _ = write_hex(&mut out, frame.pc());
        let _ = out.write_str("\n");
    }
    debug::exit(debug::EXIT_FAILURE);
    #[allow(clippy::empty_loop)]
    loop {}
}

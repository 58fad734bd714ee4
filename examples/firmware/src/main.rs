//! The ecompass pipeline as Cortex-M4F firmware, for QEMU's `mps2-an386` board.
//!
//! `cargo run --release` (in this directory) builds it for `thumbv7em-none-eabihf` and runs it in
//! `qemu-system-arm` (the runner in `.cargo/config.toml`). It runs every stage over the embedded
//! log, prints the results (`=` lines), measures each stage (`@` lines: instructions per call,
//! stack) and exits through semihosting: status 0 when every stage ran, 1 otherwise.
//!
//! Built for the host (`cargo run --target x86_64-unknown-linux-gnu`) it prints the same `=` lines
//! from the host build of the core: the reference the firmware is compared with
//! (`tests/qemu.rs` does the comparison).
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod firmware;

#[cfg(not(target_os = "none"))]
fn main() -> std::process::ExitCode {
    use ecompass_firmware::{log::Log, pipeline, report};

    struct Stdout(String);
    impl pipeline::Sink for Stdout {
        fn value(&mut self, name: &'static str, index: Option<u32>, value: f32) {
            // Writing into a String cannot fail.
            let _ = report::write_value(&mut self.0, name, index, value);
        }
    }

    let log = match Log::embedded() {
        Ok(log) => log,
        Err(e) => {
            eprintln!("the embedded log is unreadable: {e:?}");
            return std::process::ExitCode::FAILURE;
        }
    };
    println!("# host reference, log checksum 0x{:08x}", log.checksum());
    let mut out = Stdout(String::new());
    let result = pipeline::run(&log, &mut out);
    print!("{}", out.0);
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pipeline failed: {e:?}");
            std::process::ExitCode::FAILURE
        }
    }
}

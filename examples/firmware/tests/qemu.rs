//! Host equivalence, footprint and instruction counts of the firmware.
//!
//! `cargo test --target x86_64-unknown-linux-gnu -- --nocapture` (in `examples/firmware`):
//!
//! 1. builds three firmware images (`cargo build --release`, target `thumbv7em-none-eabihf`):
//!    the one that also measures every stage, the pipeline alone (`--no-default-features`), and
//!    the gyro-less compass: calibration + tilt + eCompass alone (`--no-default-features
//!    --features skip-ekf,skip-ukf`);
//! 2. runs each in `qemu-system-arm -machine mps2-an386` (the runner of `.cargo/config.toml`)
//!    with a timeout, and requires semihosting exit status 0;
//! 3. runs the same pipeline over the same embedded log on the host and requires every result to
//!    agree: bit-identical with `--features host-scalar-math`, else within [`RELATIVE_TOLERANCE`];
//! 4. reads the ELFs of the two images without measuring code: flash (`.text` + `.rodata`),
//!    static RAM (`.data` + `.bss`), no allocator, flash by origin;
//! 5. prints the firmware's measurements (instructions per call, stack) and checks every figure
//!    against its budget ([`BUDGETS`]).
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use ecompass_firmware::log::Log;
use ecompass_firmware::{pipeline, report};

const TARGET: &str = "thumbv7em-none-eabihf";
/// The firmware needs well under a second of QEMU time; a hang (fault loop) ends here.
const TIMEOUT: Duration = Duration::from_secs(120);
/// With feature `host-scalar-math` the host's glam runs the same scalar code as the target, and
/// every result must be bit-identical.
const EXACT: bool = cfg!(feature = "host-scalar-math");
/// Without it, glam's SSE2 paths on the host (`Quat`, `Vec4`) round differently from the target's
/// scalar code: a few units in the last place per operation, which the EKF and UKF carry forward
/// over 1000 steps (measured: up to 2·10⁻⁵ relative, a few hundred ulp, on the gyro-bias
/// estimates; the calibration, tilt and eCompass results stay bit-identical). The firmware may
/// differ from the host by this much relative to the result, or to 1 of its unit (°, µT, °/s)
/// when the result is smaller: 5× the largest difference seen (0.01° on a 100° heading).
const RELATIVE_TOLERANCE: f32 = 1e-4;

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The firmware images the test builds.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Image {
    /// Every stage, then the measurements of every stage.
    Measuring,
    /// Every stage, no measuring code: the whole pipeline's footprint.
    Pipeline,
    /// Calibration, tilt and eCompass only, no measuring code: what a gyro-less compass ships.
    Compass,
}

impl Image {
    /// Its cargo features, and its own target directory under the default one (so that the
    /// builds do not overwrite each other).
    fn build_options(self) -> (&'static [&'static str], Option<&'static str>) {
        match self {
            Image::Measuring => (&[], None),
            Image::Pipeline => (&["--no-default-features"], Some("pipeline-only")),
            Image::Compass => (
                &["--no-default-features", "--features", "skip-ekf,skip-ukf"],
                Some("compass-only"),
            ),
        }
    }

    /// Whether the image computes the host result `key` (the compass image has no EKF or UKF).
    fn reports(self, key: &str) -> bool {
        self != Image::Compass || !(key.starts_with("ekf.") || key.starts_with("ukf."))
    }
}

/// Builds `image` and returns the ELF's path.
fn build_firmware(image: Image) -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let target_dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest_dir().join("target"));
    let (features, subdirectory) = image.build_options();
    let target_dir = match subdirectory {
        Some(d) => target_dir.join(d),
        None => target_dir,
    };
    let mut command = Command::new(cargo);
    command
        .current_dir(manifest_dir())
        .args(["build", "--release", "--target", TARGET, "--target-dir"])
        .arg(&target_dir)
        .args(features);
    let status = command.status().expect("run cargo build for the firmware");
    assert!(status.success(), "the firmware build failed");
    let elf = target_dir.join(TARGET).join("release/ecompass-firmware");
    assert!(elf.is_file(), "no firmware image at {}", elf.display());
    elf
}

/// The QEMU command line: the runner of `.cargo/config.toml`, so that there is one definition.
fn runner() -> Vec<String> {
    let config = std::fs::read_to_string(manifest_dir().join(".cargo/config.toml"))
        .expect("read .cargo/config.toml");
    let line = config
        .lines()
        .find_map(|l| l.trim().strip_prefix("runner = \""))
        .expect("a runner line in .cargo/config.toml");
    line.trim_end_matches('"')
        .split_whitespace()
        .map(String::from)
        .collect()
}

/// Runs the image in QEMU; returns its stdout. Fails on timeout or a non-zero exit status.
fn run_in_qemu(elf: &Path) -> String {
    let runner = runner();
    let mut child = Command::new(&runner[0])
        .args(&runner[1..])
        .arg(elf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start {} (is qemu-system-arm installed?): {e}",
                runner[0]
            )
        });
    let mut stdout = child.stdout.take().expect("piped stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).map(|_| s)
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for QEMU") {
            break status;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("QEMU did not exit within {TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let output = reader
        .join()
        .expect("stdout reader")
        .expect("read QEMU's stdout");
    let mut stderr = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut stderr);
    }
    assert!(
        status.success(),
        "the firmware failed in QEMU ({status}); its output:\n{output}\nstderr:\n{stderr}"
    );
    output
}

/// The host build's results on `log`, keyed as the firmware prints them.
fn host_results(log: &Log<'_>) -> Vec<(String, f32)> {
    struct Collect(Vec<(String, f32)>);
    impl pipeline::Sink for Collect {
        fn value(&mut self, name: &'static str, index: Option<u32>, value: f32) {
            let key = match index {
                Some(i) => format!("{name}[{i}]"),
                None => name.to_string(),
            };
            self.0.push((key, value));
        }
    }
    let mut sink = Collect(Vec::new());
    pipeline::run(log, &mut sink).expect("the host pipeline runs");
    sink.0
}

/// Distance in units in the last place between two finite f32 (0 for identical bits).
fn ulps(a: f32, b: f32) -> u32 {
    fn ordered(x: f32) -> i64 {
        let bits = x.to_bits() as i32 as i64;
        if bits < 0 {
            i32::MIN as i64 - bits
        } else {
            bits
        }
    }
    (ordered(a) - ordered(b))
        .unsigned_abs()
        .min(u32::MAX as u64) as u32
}

/// Sizes of the ELF's sections, and whether an allocator is linked.
struct Elf {
    sections: BTreeMap<String, u64>,
    allocator_symbols: Vec<String>,
    /// Bytes of `.text` + `.rodata` symbols (functions and objects) by origin, see [`origin`].
    flash_by_origin: BTreeMap<String, u64>,
}

/// Where a (legacy-mangled) symbol's code comes from: the crate, and for `ecompass_core` its
/// module (`ecompass_core::fusion`). Functions are attributed with everything inlined into them.
fn origin(symbol: &str) -> String {
    let Some(mut rest) = symbol.strip_prefix("_ZN") else {
        return if symbol.starts_with("_R") {
            "other Rust (v0-mangled: panic, runtime)".into()
        } else if symbol.starts_with(".L") {
            "anonymous constants".into()
        } else if symbol.starts_with("__") || symbol.ends_with('f') {
            "compiler builtins (memcpy, f64 soft-float, fminf/fmaxf)".into()
        } else {
            "cortex-m-rt (reset, exception handlers)".into()
        };
    };
    let mut idents = Vec::new();
    while let Some(len_end) = rest.find(|c: char| !c.is_ascii_digit()).filter(|&e| e > 0) {
        let len: usize = rest[..len_end].parse().unwrap_or(0);
        let Some(ident) = rest.get(len_end..len_end + len) else {
            break;
        };
        idents.push(ident);
        rest = &rest[len_end + len..];
    }
    // `<T as Trait>::f` is mangled as one ident `_$LT$T$u20$as$u20$Trait$GT$`; its first path
    // (`crate..module..`) names the crate.
    let first = idents.first().copied().unwrap_or("");
    let path_crate = |s: &str| {
        s.split("$LT$")
            .flat_map(|p| p.split("$u20$"))
            .find_map(|p| {
                p.split_once("..")
                    .map(|(c, _)| c.trim_start_matches('_').to_string())
            })
    };
    let krate = if first.starts_with("_$LT$") || first.starts_with("$LT$") {
        path_crate(first).unwrap_or_else(|| "core".into())
    } else {
        first.to_string()
    };
    if krate == "ecompass_core" {
        let module = idents.get(1).copied().unwrap_or("");
        let module = path_crate(first)
            .and(first.split("..").nth(1))
            .unwrap_or(module);
        format!("ecompass_core::{module}")
    } else {
        krate
    }
}

fn read_elf(path: &Path) -> Elf {
    let b = std::fs::read(path).expect("read the firmware ELF");
    assert_eq!(&b[0..4], b"\x7fELF", "not an ELF file");
    assert_eq!(b[4], 1, "not a 32-bit ELF");
    let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]) as usize;
    let (shoff, shentsize, shnum, shstrndx) =
        (u32_at(0x20), u16_at(0x2e), u16_at(0x30), u16_at(0x32));
    let header = |i: usize| shoff + i * shentsize;
    let name_at = |table: usize, offset: usize| {
        let start = table + offset;
        let end = start
            + b[start..]
                .iter()
                .position(|&c| c == 0)
                .expect("NUL-terminated name");
        String::from_utf8_lossy(&b[start..end]).into_owned()
    };
    let shstrtab = u32_at(header(shstrndx) + 16);
    let section_names: Vec<String> = (0..shnum)
        .map(|i| name_at(shstrtab, u32_at(header(i))))
        .collect();
    let mut sections = BTreeMap::new();
    let mut allocator_symbols = Vec::new();
    let mut flash_by_origin = BTreeMap::new();
    for i in 0..shnum {
        let h = header(i);
        let (name, kind, offset, size, link) = (
            u32_at(h),
            u32_at(h + 4),
            u32_at(h + 16),
            u32_at(h + 20),
            u32_at(h + 24),
        );
        sections.insert(name_at(shstrtab, name), size as u64);
        if kind == 2 {
            // SHT_SYMTAB: 16-byte entries, names in the section it links to.
            let strtab = u32_at(header(link) + 16);
            for entry in (offset..offset + size).step_by(16) {
                let symbol = name_at(strtab, u32_at(entry));
                let (size, kind, section) = (
                    u32_at(entry + 8) as u64,
                    b[entry + 12] & 0xf,
                    u16_at(entry + 14),
                );
                let in_flash = section_names
                    .get(section)
                    .is_some_and(|n| n == ".text" || n == ".rodata");
                if in_flash && (kind == 1 || kind == 2) && size > 0 {
                    *flash_by_origin.entry(origin(&symbol)).or_insert(0) += size;
                }
                // `__rust_alloc` and friends are the allocator shim; `__rg_`/`__rdl_` its
                // implementations; mangled `alloc::alloc` paths would be the alloc crate.
                if [
                    "__rust_alloc",
                    "__rust_dealloc",
                    "__rg_alloc",
                    "__rdl_alloc",
                    "5alloc5alloc",
                ]
                .iter()
                .any(|s| symbol.contains(s))
                {
                    allocator_symbols.push(symbol);
                }
            }
        }
    }
    Elf {
        sections,
        allocator_symbols,
        flash_by_origin,
    }
}

/// Runs `elf` in QEMU and checks its results against the host's; returns its output.
fn run_and_compare(elf: &Path, log: &Log<'_>, host: &[(String, f32)]) -> String {
    let output = run_in_qemu(elf);
    let name = elf.display();

    // Same data on both sides.
    let checksum = format!("log checksum 0x{:08x}", log.checksum());
    assert!(
        output.lines().next().is_some_and(|l| l.contains(&checksum)),
        "{name} ran on other data than the host ({checksum}); its output:\n{output}"
    );
    assert!(
        output.lines().any(|l| l == "# done"),
        "{name} did not finish:\n{output}"
    );

    // Equivalence: the same results, in the same order, within f32 rounding.
    let firmware: Vec<(&str, f32)> = output.lines().filter_map(report::parse_value).collect();
    assert_eq!(
        firmware.iter().map(|(k, _)| *k).collect::<Vec<_>>(),
        host.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>(),
        "{name} and the host report different results"
    );
    let mut identical = 0;
    let mut worst: Option<(f32, String)> = None;
    for ((key, fw), (_, h)) in firmware.iter().zip(host) {
        assert!(
            fw.is_finite() && h.is_finite(),
            "{key}: firmware {fw}, host {h}"
        );
        let diff = (fw - h).abs();
        identical += (fw.to_bits() == h.to_bits()) as usize;
        let scale = h.abs().max(1.0);
        let tolerance = if EXACT {
            0.0
        } else {
            RELATIVE_TOLERANCE * scale
        };
        assert!(
            diff <= tolerance,
            "{key}: firmware {fw:e} vs host {h:e}: {diff:e} apart ({} ulp), tolerance {tolerance:e}",
            ulps(*fw, *h)
        );
        let relative = diff / scale;
        if diff > 0.0 && worst.as_ref().is_none_or(|(r, _)| relative > *r) {
            let text = format!("{key}, {} ulp, {relative:.1e} relative", ulps(*fw, *h));
            worst = Some((relative, text));
        }
    }
    println!(
        "host equivalence of {name} ({}): {} results, {identical} bit-identical{}",
        if EXACT {
            "host glam scalar-math: bit-exact required"
        } else {
            "default host build: within 1e-4 relative"
        },
        host.len(),
        match &worst {
            Some((_, w)) => format!("; largest difference: {w}"),
            None => String::new(),
        }
    );
    output
}

/// The footprint of an image without measuring code, from its ELF and its output.
struct Footprint {
    /// `.text` + `.rodata`, B.
    flash: u64,
    /// `.data` + `.bss` + the painted peak stack, B.
    ram_and_stack: u64,
}

/// Reads and prints the footprint of `elf`, which printed `output`.
fn footprint(what: &str, elf_path: &Path, output: &str) -> Footprint {
    let elf = read_elf(elf_path);
    let size = |name: &str| elf.sections.get(name).copied().unwrap_or(0);
    let (text, rodata, data, bss) = (size(".text"), size(".rodata"), size(".data"), size(".bss"));
    let (vectors, log_bytes) = (size(".vector_table"), size(".ecompass_log"));
    assert!(log_bytes > 0, "the log is not in its own section");
    assert!(
        elf.allocator_symbols.is_empty(),
        "an allocator is linked: {:?}",
        elf.allocator_symbols
    );
    let stack_peak: u64 = output
        .lines()
        .find_map(|l| l.strip_prefix("@ stack peak "))
        .and_then(|v| v.trim().parse().ok())
        .expect("the firmware reports its peak stack");
    let flash = text + rodata;
    let ram = data + bss;
    println!("footprint of {what}, {}:", elf_path.display());
    println!(
        "  flash .text + .rodata       {:>7} B = {:>6.2} KiB",
        flash,
        kib(flash)
    );
    println!("    .text {text} B, .rodata {rodata} B; also in flash: .vector_table {vectors} B, .data init {data} B");
    println!("    embedded log (.ecompass_log, not counted) {log_bytes} B");
    println!("  static RAM .data + .bss     {:>7} B", ram);
    println!("  peak stack                  {:>7} B", stack_peak);
    println!(
        "  static RAM + peak stack     {:>7} B = {:>6.2} KiB",
        ram + stack_peak,
        kib(ram + stack_peak)
    );
    println!("  allocator linked            no");
    println!("  flash by origin (symbol sizes; a function counts with what is inlined into it):");
    let mut by_size: Vec<_> = elf.flash_by_origin.iter().collect();
    by_size.sort_by(|a, b| b.1.cmp(a.1));
    for (origin, bytes) in by_size {
        println!("    {:>7} B  {origin}", bytes);
    }
    Footprint {
        flash,
        ram_and_stack: ram + stack_peak,
    }
}

#[test]
fn firmware_in_qemu_matches_the_host_and_reports_its_footprint() {
    let log = Log::embedded().expect("the embedded log parses");
    let host = host_results(&log);
    // The image that measures, the pipeline alone and the compass alone: all must compute what
    // the host does (the compass image the host's results of its stages).
    let measuring = build_firmware(Image::Measuring);
    let output = run_and_compare(&measuring, &log, &host);
    let pipeline_elf = build_firmware(Image::Pipeline);
    let pipeline_output = run_and_compare(&pipeline_elf, &log, &host);
    let compass_host: Vec<_> = host
        .iter()
        .filter(|(key, _)| Image::Compass.reports(key))
        .cloned()
        .collect();
    let compass_elf = build_firmware(Image::Compass);
    let compass_output = run_and_compare(&compass_elf, &log, &compass_host);

    let pipeline = footprint(
        "the whole pipeline (--no-default-features: no measuring code)",
        &pipeline_elf,
        &pipeline_output,
    );
    let compass = footprint(
        "calibration + tilt + eCompass (--no-default-features --features skip-ekf,skip-ukf)",
        &compass_elf,
        &compass_output,
    );
    println!("measurements (QEMU mps2-an386, -icount shift=0):");
    for line in output.lines().filter(|l| l.starts_with('@')) {
        println!("  {line}");
    }
    check_budgets(
        &Sizes {
            pipeline_flash: pipeline.flash,
            compass_flash: compass.flash,
            ram_and_stack: pipeline.ram_and_stack,
        },
        &output,
    );
}

/// The size figures the budgets check, B.
struct Sizes {
    /// Flash of the whole pipeline's image.
    pipeline_flash: u64,
    /// Flash of the calibration + tilt + eCompass image.
    compass_flash: u64,
    /// Static RAM + peak stack of the whole pipeline's image.
    ram_and_stack: u64,
}

/// One budget: the goal, and the guard the test enforces — the goal where it is met,
/// else the level measured when the guard was set plus about 3 % (flash and instruction counts
/// in QEMU are deterministic for one toolchain), so that nothing grows unnoticed while the goal
/// is still out of reach.
struct Budget {
    what: &'static str,
    goal: f64,
    guard: f64,
}

const BUDGETS: [Budget; 9] = [
    Budget {
        what: FLASH_PIPELINE,
        goal: 48.0 * 1024.0,
        guard: 90_500.0,
    },
    Budget {
        what: FLASH_COMPASS,
        goal: 24.0 * 1024.0,
        guard: 64_600.0,
    },
    Budget {
        what: RAM_AND_STACK,
        goal: 12.0 * 1024.0,
        guard: 12.0 * 1024.0,
    },
    Budget {
        what: "calibration.add",
        goal: 300.0,
        guard: 530.0,
    },
    Budget {
        what: "calibration.solve",
        goal: 5.0e6,
        guard: 5.0e6,
    },
    Budget {
        what: "ecompass.update",
        goal: 1_200.0,
        guard: 1_370.0,
    },
    Budget {
        what: "ekf.update_9d",
        goal: 3_500.0,
        guard: 3_500.0,
    },
    Budget {
        what: "ukf.update_9d",
        goal: 15_000.0,
        guard: 15_000.0,
    },
    Budget {
        what: "tilt_compensated_heading",
        goal: f64::INFINITY,
        guard: 265.0,
    },
];

/// The mean instructions per call the firmware reported for `stage`.
fn instructions_per_call(output: &str, stage: &str) -> Option<f64> {
    let prefix = format!("@ icount {stage} ");
    let line = output.lines().find(|l| l.starts_with(&prefix))?;
    let mut words = line.split_whitespace();
    words.find(|w| *w == "instructions_per_call")?;
    words.next()?.parse().ok()
}

const FLASH_PIPELINE: &str = "flash, whole pipeline, B";
const FLASH_COMPASS: &str = "flash, cal+tilt+eCompass, B";
const RAM_AND_STACK: &str = "static RAM + peak stack, B";

/// Prints every budget beside its figure and fails on any figure beyond its guard.
fn check_budgets(sizes: &Sizes, output: &str) {
    println!(
        "budgets (goal: the issue's; guard: what this test enforces; flash = .text + .rodata):"
    );
    let mut over = Vec::new();
    for b in &BUDGETS {
        let measured = match b.what {
            FLASH_PIPELINE => Some(sizes.pipeline_flash as f64),
            FLASH_COMPASS => Some(sizes.compass_flash as f64),
            RAM_AND_STACK => Some(sizes.ram_and_stack as f64),
            stage => instructions_per_call(output, stage),
        };
        let measured = measured.unwrap_or_else(|| panic!("no figure for {}", b.what));
        let verdict = match (measured <= b.goal, measured <= b.guard) {
            (true, _) => "goal met",
            (false, true) => "goal missed, within its guard",
            (false, false) => "OVER ITS GUARD",
        };
        println!(
            "  {:<28} {:>12.0}  goal {:>10.0}  guard {:>10.0}  {verdict}",
            b.what, measured, b.goal, b.guard
        );
        if measured > b.guard {
            over.push(format!("{}: {measured} > {}", b.what, b.guard));
        }
    }
    assert!(over.is_empty(), "over budget: {over:?}");
}

fn kib(bytes: u64) -> f64 {
    bytes as f64 / 1024.0
}

#[test]
fn the_budgets_fail_a_figure_beyond_its_guard() {
    let stages = |over: Option<&str>| {
        BUDGETS
            .iter()
            .filter(|b| !b.what.contains(", B"))
            .map(|b| {
                let x = if over == Some(b.what) {
                    b.guard + 1.0
                } else {
                    b.guard
                };
                format!(
                    "@ icount {} calls 10 instructions_per_call {x:.2} resolution 0.08\n",
                    b.what
                )
            })
            .collect::<String>()
    };
    let guard = |what: &str| BUDGETS.iter().find(|b| b.what == what).unwrap().guard as u64;
    let at_guard = Sizes {
        pipeline_flash: guard(FLASH_PIPELINE),
        compass_flash: guard(FLASH_COMPASS),
        ram_and_stack: guard(RAM_AND_STACK),
    };
    check_budgets(&at_guard, &stages(None));
    for stage in ["ecompass.update", "ukf.update_9d"] {
        let out = stages(Some(stage));
        assert!(std::panic::catch_unwind(|| check_budgets(&at_guard, &out)).is_err());
    }
    let over = [
        Sizes {
            pipeline_flash: at_guard.pipeline_flash + 1,
            ..at_guard
        },
        Sizes {
            compass_flash: at_guard.compass_flash + 1,
            ..at_guard
        },
        Sizes {
            ram_and_stack: at_guard.ram_and_stack + 1,
            ..at_guard
        },
    ];
    for sizes in &over {
        assert!(std::panic::catch_unwind(|| check_budgets(sizes, &stages(None))).is_err());
    }
}

#!/usr/bin/env python3
"""Where one stage's instructions go: a flat profile from QEMU's translation-block trace.

    python3 scripts/profile.py ekf.update_9d        # in examples/firmware; any stage name of
                                                    # src/firmware/bench.rs
Builds the firmware with ECOMPASS_FIRMWARE_ONLY=<stage> (only that stage is measured, on 100
samples), runs it in QEMU with `-d in_asm,exec,nochain` streamed through a FIFO, counts the
guest instructions of every executed translation block from the stage's start on (the
`profile_start` marker) and attributes them to the source function and file of the block's first
instruction, inlining resolved through the debug info (`addr2line -i`). Needs binutils (`nm`,
`addr2line`). A development tool, not part of the test.
"""
import collections, os, re, subprocess, sys, tempfile, threading

stage = sys.argv[1] if len(sys.argv) > 1 else "ekf.update_9d"
top = int(sys.argv[2]) if len(sys.argv) > 2 else 25
here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
target_dir = os.path.join(here, "target", "profile")
env = dict(os.environ, ECOMPASS_FIRMWARE_ONLY=stage)
subprocess.run(["cargo", "build", "--release", "--target-dir", target_dir], cwd=here, env=env, check=True)
elf = os.path.join(target_dir, "thumbv7em-none-eabihf", "release", "ecompass-firmware")

symbols = []
for line in subprocess.run(["nm", "-n", "-C", "-S", "--defined-only", elf], capture_output=True, text=True, check=True).stdout.splitlines():
    parts = line.split(" ", 3)
    if len(parts) == 4 and parts[2].lower() == "t":
        symbols.append((int(parts[0], 16) & ~1, int(parts[1], 16), parts[3]))  # no Thumb bit
symbols.sort()
starts = [s[0] for s in symbols]

def function_of(pc):
    import bisect
    i = bisect.bisect_right(starts, pc & ~1) - 1
    if i >= 0 and pc < symbols[i][0] + max(symbols[i][1], 1):
        return symbols[i][2]
    return "?"

tmp = tempfile.mkdtemp()
fifo = os.path.join(tmp, "trace")
os.mkfifo(fifo)
runner = ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
          "-serial", "none", "-semihosting-config", "enable=on,target=native", "-icount", "shift=0",
          "-d", "in_asm,exec,nochain", "-D", fifo, "-kernel", elf]
qemu = subprocess.Popen(runner, stdout=subprocess.PIPE, text=True)
out = []
reader = threading.Thread(target=lambda: out.extend(qemu.stdout))
reader.start()

marker = [a for a, _, name in symbols if name.endswith("bench::profile_start")]
assert marker, "no profile_start symbol"
marker = marker[0]
counting = False
size = {}  # translation block start pc -> guest instructions
counts = collections.Counter()
current, n = None, 0
insn = re.compile(r"^0x([0-9a-f]{8}):")
trace = re.compile(r"^Trace \d+: \S+ \[[0-9a-f]+/([0-9a-f]+)/")
with open(fifo) as f:
    for line in f:
        m = trace.match(line)
        if m:
            if current is not None:
                size[current] = n
                current = None
            pc = int(m.group(1), 16)
            counting = counting or pc == marker
            if counting:
                counts[pc] += 1
            continue
        m = insn.match(line)
        if m:
            if current is None:
                current, n = int(m.group(1), 16), 0
            n += 1
        elif line.startswith("----") and current is not None:
            size[current] = n
            current = None
qemu.wait()
reader.join()
pcs = sorted(counts)
lines = subprocess.run(["addr2line", "-e", elf, "-f", "-i", "-C", "-a"] + [hex(p) for p in pcs],
                       capture_output=True, text=True, check=True).stdout.splitlines()
where = {}  # pc -> (innermost function, its file)
i = 0
while i < len(lines):
    pc = int(lines[i], 16)
    function, location = lines[i + 1], lines[i + 2]
    i += 3
    while i < len(lines) and not lines[i].startswith("0x"):
        i += 2
    function = re.sub(r"::h[0-9a-f]{16}$", "", function)
    where[pc] = (function, re.sub(r":\d+.*$", "", location).split("/src/")[-1])
per_function, per_file = collections.Counter(), collections.Counter()
for pc, c in counts.items():
    function, file = where.get(pc, (function_of(pc), "?"))
    per_function[function] += c * size.get(pc, 0)
    per_file[file] += c * size.get(pc, 0)
total = sum(per_function.values())
print("".join(l for l in out if l.startswith("@ icount")), end="")
print(f"{total} guest instructions traced ({stage}: its measurement on 100 samples, 4 passes)")
print("by source function (innermost, after inlining):")
for name, c in per_function.most_common(top):
    print(f"{100 * c / total:6.2f} %  {c:>11}  {name}")
categories = [
    ("f64 soft-float (libm's sinf/cosf kernels work in f64)", re.compile(
        r"compiler_builtins::float|^<u64|^<i64|^<f64|^<u32 as core::ops::bit|k_sinf|k_cosf|rem_pio2f|::sinf|::cosf|::sincosf")),
    ("software sqrtf (libm's generic sqrt)", re.compile(r"sqrt")),
    ("measuring harness (stack paint/scan, log decoding)", re.compile(
        r"ecompass_firmware::firmware::stack|ecompass_firmware::log|read_volatile|write_volatile")),
]
per_category = collections.Counter()
for name, c in per_function.items():
    for label, pattern in categories:
        if pattern.search(name):
            per_category[label] += c
            break
    else:
        per_category["everything else"] += c
print("by kind (approximate: by the innermost function's name):")
for label, c in per_category.most_common():
    print(f"{100 * c / total:6.2f} %  {c:>11}  {label}")
print("by source file:")
for name, c in per_file.most_common(12):
    print(f"{100 * c / total:6.2f} %  {c:>11}  {name}")

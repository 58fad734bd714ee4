//! The line protocol between the firmware and the host test.
//!
//! * `= name[index] 0xBITS value`: one result (`index` absent for a summary); `BITS` is the
//!   IEEE-754 pattern of the f32, exact; `value` is the same number rounded for people.
//! * `@ key value...`: a measurement (instructions, stack); the host test prints these.
//! * `# text`: commentary for people.
use core::fmt::{self, Write};

use crate::fixed::Fixed;

/// Writes one `=` result line.
pub fn write_value(w: &mut dyn Write, name: &str, index: Option<u32>, value: f32) -> fmt::Result {
    match index {
        Some(i) => write!(w, "= {name}[{i}]")?,
        None => write!(w, "= {name}")?,
    }
    writeln!(w, " 0x{:08x} {}", value.to_bits(), Fixed(value, 3))
}

/// Parses a `=` line into `(key, value)`, the key being `name` or `name[index]`.
pub fn parse_value(line: &str) -> Option<(&str, f32)> {
    let mut words = line.strip_prefix("= ")?.split_whitespace();
    let key = words.next()?;
    let bits = words.next()?.strip_prefix("0x")?;
    let bits = u32::from_str_radix(bits, 16).ok()?;
    Some((key, f32::from_bits(bits)))
}

//! The line protocol between the firmware and the host test.
//!
//! * `= name[index] 0xBITS value`: one result (`index` absent for a summary); `BITS` is the
//!   IEEE-754 pattern of the f32, exact; `value` is the same number rounded for people.
//! * `@ key value...`: a measurement (instructions, stack); the host test prints these.
//! * `# text`: commentary for people.
//!
//! Lines are written piece by piece through [`Write::write_str`] only, with the numbers
//! formatted here ([`write_u32`], [`write_hex`], [`crate::fixed::write_fixed`]): `write!` would
//! link `core::fmt`'s formatting machinery (argument tables, padding, `Display` for `str` and
//! integers: about 5 KB of flash) into an image that needs none of it. The writers are generic,
//! not `&mut dyn Write`, because a `dyn Write` vtable holds `write_fmt` and so links it.
use core::fmt::{self, Write};

use crate::fixed::write_fixed;

/// Writes one `=` result line.
pub fn write_value<W: Write + ?Sized>(
    w: &mut W,
    name: &str,
    index: Option<u32>,
    value: f32,
) -> fmt::Result {
    w.write_str("= ")?;
    w.write_str(name)?;
    if let Some(i) = index {
        w.write_str("[")?;
        write_u32(w, i)?;
        w.write_str("]")?;
    }
    w.write_str(" ")?;
    write_hex(w, value.to_bits())?;
    w.write_str(" ")?;
    write_fixed(w, value, 3)?;
    w.write_str("\n")
}

/// Writes `n` in decimal.
pub fn write_u32<W: Write + ?Sized>(w: &mut W, n: u32) -> fmt::Result {
    let mut digits = [0u8; 10];
    let mut start = digits.len();
    let mut rest = n;
    loop {
        start -= 1;
        digits[start] = b'0' + (rest % 10) as u8;
        rest /= 10;
        if rest == 0 {
            break;
        }
    }
    write_ascii(w, &digits[start..])
}

/// Writes `n` as `0x` and eight lower-case hexadecimal digits.
pub fn write_hex<W: Write + ?Sized>(w: &mut W, n: u32) -> fmt::Result {
    let mut digits = *b"0x00000000";
    for (k, d) in digits[2..].iter_mut().enumerate() {
        let nibble = (n >> (28 - 4 * k)) & 0xf;
        *d = b"0123456789abcdef"[nibble as usize];
    }
    write_ascii(w, &digits)
}

/// Writes bytes that are ASCII by construction.
pub(crate) fn write_ascii<W: Write + ?Sized>(w: &mut W, ascii: &[u8]) -> fmt::Result {
    w.write_str(core::str::from_utf8(ascii).map_err(|_| fmt::Error)?)
}

/// Parses a `=` line into `(key, value)`, the key being `name` or `name[index]`.
pub fn parse_value(line: &str) -> Option<(&str, f32)> {
    let mut words = line.strip_prefix("= ")?.split_whitespace();
    let key = words.next()?;
    let bits = words.next()?.strip_prefix("0x")?;
    let bits = u32::from_str_radix(bits, 16).ok()?;
    Some((key, f32::from_bits(bits)))
}

//! Fixed-point decimal display of an `f32` (`Fixed(x, 3)` prints `-12.345`), so that the firmware
//! can print readable numbers without linking `core::fmt`'s float formatting. The exact values are
//! printed as IEEE-754 bit patterns next to it; this is for people.
use core::fmt::{self, Write};

use crate::report::{write_ascii, write_u32};

/// `Fixed(value, decimals)`: `value` rounded to `decimals` (0–6) decimal places; `big` when
/// `|value| · 10^decimals` does not fit in 32 bits.
#[derive(Clone, Copy, Debug)]
pub struct Fixed(pub f32, pub u32);

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_fixed(f, self.0, self.1)
    }
}

/// Writes what [`Fixed`]`(value, decimals)` displays, through `write_str` alone (see
/// [`crate::report`] for why).
pub fn write_fixed<W: Write + ?Sized>(w: &mut W, value: f32, decimals: u32) -> fmt::Result {
    let decimals = decimals.min(6);
    if value.is_nan() {
        return w.write_str("NaN");
    }
    // u32 arithmetic: u64 division would link a software divide routine for this alone.
    let scale = 10u32.pow(decimals);
    let magnitude = value.abs() * scale as f32 + 0.5;
    if magnitude.is_nan() || magnitude >= 4.0e9 {
        return w.write_str(if value < 0.0 { "-big" } else { "big" });
    }
    let scaled = magnitude as u32;
    if value < 0.0 && scaled != 0 {
        w.write_str("-")?;
    }
    let (int, frac) = (scaled / scale, scaled % scale);
    write_u32(w, int)?;
    if decimals == 0 {
        return Ok(());
    }
    // `frac < 10^decimals`: its digits, zero-padded to `decimals`.
    let mut digits = [b'0'; 7];
    digits[0] = b'.';
    let mut rest = frac;
    for d in digits[1..=decimals as usize].iter_mut().rev() {
        *d = b'0' + (rest % 10) as u8;
        rest /= 10;
    }
    write_ascii(w, &digits[..=decimals as usize])
}

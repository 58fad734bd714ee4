//! Fixed-point decimal display of an `f32` (`Fixed(x, 3)` prints `-12.345`), so that the firmware
//! can print readable numbers without linking `core::fmt`'s float formatting. The exact values are
//! printed as IEEE-754 bit patterns next to it; this is for people.
use core::fmt;

/// `Fixed(value, decimals)`: `value` rounded to `decimals` (0–6) decimal places; `big` when
/// `|value| · 10^decimals` does not fit in 32 bits.
#[derive(Clone, Copy, Debug)]
pub struct Fixed(pub f32, pub u32);

impl fmt::Display for Fixed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Fixed(value, decimals) = *self;
        let decimals = decimals.min(6);
        if value.is_nan() {
            return f.write_str("NaN");
        }
        // u32 arithmetic: u64 division would link a software divide routine for this alone.
        let scale = 10u32.pow(decimals);
        let magnitude = value.abs() * scale as f32 + 0.5;
        if magnitude.is_nan() || magnitude >= 4.0e9 {
            return f.write_str(if value < 0.0 { "-big" } else { "big" });
        }
        let scaled = magnitude as u32;
        let sign = if value < 0.0 && scaled != 0 { "-" } else { "" };
        let (int, frac) = (scaled / scale, scaled % scale);
        if decimals == 0 {
            write!(f, "{sign}{int}")
        } else {
            write!(f, "{sign}{int}.{frac:0width$}", width = decimals as usize)
        }
    }
}

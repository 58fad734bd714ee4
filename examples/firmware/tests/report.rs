//! The line protocol's hand-written number formatting (`report`, `fixed`: no `core::fmt` in the
//! firmware) prints what `core::fmt` would, and parses back to the same bits.
use ecompass_firmware::fixed::write_fixed;
use ecompass_firmware::report::{parse_value, write_hex, write_u32, write_value};

/// The decimal the firmware printed through `write!` before: the value rounded to `decimals`
/// places in u32 arithmetic, `big` beyond 32 bits.
fn reference(value: f32, decimals: u32) -> String {
    let decimals = decimals.min(6);
    if value.is_nan() {
        return "NaN".into();
    }
    let scale = 10u32.pow(decimals);
    let magnitude = value.abs() * scale as f32 + 0.5;
    if magnitude >= 4.0e9 {
        return if value < 0.0 { "-big" } else { "big" }.into();
    }
    let scaled = magnitude as u32;
    let sign = if value < 0.0 && scaled != 0 { "-" } else { "" };
    let (int, frac) = (scaled / scale, scaled % scale);
    if decimals == 0 {
        format!("{sign}{int}")
    } else {
        format!("{sign}{int}.{frac:0width$}", width = decimals as usize)
    }
}

#[test]
fn result_lines_are_what_format_would_print() {
    let values = [
        0.0f32,
        -0.0,
        -1.5,
        123.456_79,
        1e-9,
        -4.0e9,
        f32::NAN,
        f32::INFINITY,
    ];
    for index in [None, Some(0), Some(7), Some(u32::MAX)] {
        for value in values {
            let mut line = String::new();
            write_value(&mut line, "stage.x_deg", index, value).unwrap();
            let key = match index {
                Some(i) => format!("stage.x_deg[{i}]"),
                None => "stage.x_deg".into(),
            };
            let expected = format!(
                "= {key} 0x{:08x} {}\n",
                value.to_bits(),
                reference(value, 3)
            );
            assert_eq!(line, expected);
            let (k, v) = parse_value(line.trim_end()).unwrap();
            assert_eq!((k, v.to_bits()), (key.as_str(), value.to_bits()));
        }
    }
}

#[test]
fn integers_print_as_format_does() {
    for n in [0u32, 9, 10, 99, 100, 65_535, 1_000_000_007, u32::MAX] {
        let (mut dec, mut hex) = (String::new(), String::new());
        write_u32(&mut dec, n).unwrap();
        write_hex(&mut hex, n).unwrap();
        assert_eq!(dec, n.to_string());
        assert_eq!(hex, format!("0x{n:08x}"));
    }
}

#[test]
fn fixed_rounds_and_pads() {
    for decimals in 0..=7 {
        for k in -3000..=3000 {
            let v = k as f32 * 0.012_345_6;
            let mut s = String::new();
            write_fixed(&mut s, v, decimals).unwrap();
            assert_eq!(s, reference(v, decimals), "{v} {decimals}");
        }
    }
    let show = |v: f32, d: u32| {
        let mut s = String::new();
        write_fixed(&mut s, v, d).unwrap();
        s
    };
    assert_eq!(show(-12.3456, 3), "-12.346");
    assert_eq!(show(0.05, 3), "0.050");
    assert_eq!(show(-0.0001, 3), "0.000");
    assert_eq!(show(7.9, 0), "8");
    assert_eq!(show(1.0, 6), "1.000000");
    assert_eq!(show(2.5, 9), "2.500000");
    assert_eq!(show(f32::NAN, 3), "NaN");
    assert_eq!(show(-1e12, 3), "-big");
    assert_eq!(show(f32::INFINITY, 1), "big");
}

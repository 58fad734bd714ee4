#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| ecompass_fuzz::calibrate(data));

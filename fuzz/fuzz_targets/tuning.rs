#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| armctl_fuzz::tuning(data));

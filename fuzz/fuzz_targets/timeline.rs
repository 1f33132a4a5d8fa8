#![no_main]
use libfuzzer_sys::fuzz_target;

// Timeline TOML: parsing and every rule of the file itself.
fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = marionette_script::timeline::TimelineSpec::parse("fuzz.toml", text);
    }
});

#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = marionette_pointcache::read_mdd(data) {
        let _ = m.to_cache();
    }
});

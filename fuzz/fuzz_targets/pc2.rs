#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(p) = marionette_pointcache::read_pc2(data) {
        let _ = p.to_cache(30.0);
    }
});

#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(bvh) = marionette_bvh::parse_bytes(data) {
        let _ = bvh.to_model("fuzz");
    }
});

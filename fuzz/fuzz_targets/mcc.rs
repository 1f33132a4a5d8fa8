#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(asset) = marionette_core::compress::CompressedAsset::from_bytes(data) {
        let _ = asset.to_model();
    }
});

#![no_main]
use libfuzzer_sys::fuzz_target;

// JSON and GLB; no base folder, so external URIs are refused without touching the disk.
fuzz_target!(|data: &[u8]| {
    let _ = marionette_gltf::load_slice(data, None);
    let _ = marionette_gltf::material::load_materials_slice(data, None);
});

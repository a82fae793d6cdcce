//! Consumes arbitrary bytes as a scene file and produces nothing but the
//! requirement that loading ends in a scene or an error, never a panic.
//! Run with `cargo +nightly fuzz run scene` from the repository root.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = sparsph::Scene::parse(text, "fuzz.toml", "fuzz", &[]);
    }
});

//! Consumes arbitrary bytes as a checkpoint file and produces nothing but
//! the requirement that decoding ends in a checkpoint or an error, never a
//! panic. Run with `cargo +nightly fuzz run checkpoint`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = sparsph::io::checkpoint::decode(data);
});

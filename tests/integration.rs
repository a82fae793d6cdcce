//! Consumes the public API and the built binary and produces the
//! integration test suite, one module per behaviour area.

mod integration {
    mod bench;
    mod cli;
    mod continuity;
    mod distributed;
    mod fuzz;
    mod hash_stats;
    mod neighbors;
    mod output;
    mod physics;
    mod probes;
    mod ranks;
    mod readers;
    mod resumed;
    mod solids;
    mod sources;
    mod sparse;
    #[cfg(feature = "surface")]
    mod surface;
    mod survive;
    mod tension;
    mod validation;
}

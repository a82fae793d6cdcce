//! Consumes the public API and the built binary and produces the
//! integration test suite, one module per behaviour area.

mod integration {
    mod cli;
    mod neighbors;
    mod output;
    mod physics;
    mod sparse;
    mod validation;
}

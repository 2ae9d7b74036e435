//! The integration tests' package holds no library code: its tests are the `tests` target
//! (tests.rs), and this empty library only gives Cargo a package to hang them on.

//! Cargo builds a package's binaries only for that package's integration tests; this one makes
//! `cargo test` at the workspace root build `pfrac` before the workspace's test binary (tests/),
//! which runs it as a child process (kill and resume, concurrent runs), starts.

use std::process::Command;

#[test]
fn pfrac_binary_is_built_and_answers_help() {
    let out = Command::new(env!("CARGO_BIN_EXE_pfrac"))
        .args(["sweep", "--help"])
        .output()
        .expect("run pfrac");
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("resume"));
}

//! Helpers shared by the integration tests: the real `pfrac` binary.

use std::path::{Path, PathBuf};

/// `target/<profile>/pfrac`, built by `cargo test --workspace` (the README's test command).
pub fn pfrac() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .join("pfrac");
    assert!(
        bin.exists(),
        "{} is missing: run `cargo test --workspace` at the workspace root, which builds it",
        bin.display()
    );
    bin
}

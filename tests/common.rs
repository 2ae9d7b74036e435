//! Helpers shared by the integration tests: the real `pfrac` binary, its output as text, and
//! read-only SQL on a store.

use sqlx::sqlite::SqliteConnectOptions;
use sqlx::ConnectOptions;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `target/<profile>/pfrac`, refusing a binary older than the sources it is built from (the
/// crates' `.rs` files outside examples/, benches/ and tests/).
pub fn pfrac() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let bin = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>")
        .join("pfrac");
    assert!(
        bin.exists(),
        "{} is missing: run `cargo test` at the workspace root, which builds it, or \
         `cargo build -p pfrac` with the same profile",
        bin.display()
    );
    let built = std::fs::metadata(&bin).and_then(|m| m.modified()).unwrap();
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates");
    if let Some(newer) = newest_source(&crates).filter(|(t, _)| *t > built) {
        panic!(
            "{} is older than {}: rebuild it (`cargo test` at the workspace root does)",
            bin.display(),
            newer.1.display()
        );
    }
    bin
}

fn newest_source(dir: &Path) -> Option<(std::time::SystemTime, PathBuf)> {
    let mut best: Option<(std::time::SystemTime, PathBuf)> = None;
    for e in std::fs::read_dir(dir).ok()?.flatten() {
        let p = e.path();
        let cand = if p.is_dir() {
            // Examples, benches and a crate's own tests are not built into the binary: editing
            // one must not make every test refuse a binary that cargo (rightly) did not rebuild.
            let skip = ["target", "examples", "benches", "tests"];
            if p.file_name().is_some_and(|n| skip.iter().any(|s| n == *s)) {
                None
            } else {
                newest_source(&p)
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            e.metadata()
                .and_then(|m| m.modified())
                .ok()
                .map(|t| (t, p.clone()))
        } else {
            None
        };
        match (&best, cand) {
            (Some(b), Some(c)) if c.0 > b.0 => best = Some(c),
            (None, Some(c)) => best = Some(c),
            _ => {}
        }
    }
    best
}

pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

pub type BoxFuture<'a, T> = std::pin::Pin<Box<dyn std::future::Future<Output = T> + Send + 'a>>;

/// Runs SQL against a store, read-only, from the test (a user's `sqlite3` would see the same).
pub fn sql<T: Send + 'static>(
    db: &Path,
    f: impl FnOnce(&mut sqlx::SqliteConnection) -> BoxFuture<'_, T> + Send + 'static,
) -> T {
    connect_and_run(db, true, f)
}

/// Like [`sql`], writing: for a test that changes a store as another program could.
pub fn sql_write<T: Send + 'static>(
    db: &Path,
    f: impl FnOnce(&mut sqlx::SqliteConnection) -> BoxFuture<'_, T> + Send + 'static,
) -> T {
    connect_and_run(db, false, f)
}

fn connect_and_run<T: Send + 'static>(
    db: &Path,
    read_only: bool,
    f: impl FnOnce(&mut sqlx::SqliteConnection) -> BoxFuture<'_, T> + Send + 'static,
) -> T {
    let db = db.to_path_buf();
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
        .block_on(async move {
            let mut c = SqliteConnectOptions::new()
                .filename(&db)
                .read_only(read_only)
                .create_if_missing(!read_only)
                .busy_timeout(Duration::from_secs(30))
                .connect()
                .await
                .unwrap();
            f(&mut c).await
        })
}

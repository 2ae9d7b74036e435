//! Opening a store: refusing what is not a healthy pfrac store, creating a new one in WAL mode,
//! migrating (with the reworded migrations' old checksums accepted), and bringing scenes stored by
//! an earlier pfrac to the current canonical form; and the hints a campaign written before a
//! default changed needs.

use super::*;

pub(super) static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("../../migrations");

/// The migrations whose text changed after stores applied them (their comments only; the SQL is
/// the same), by version, with the SHA-384 checksum of the text those stores applied
/// ([`Store::reword_migrations`]).
pub(crate) const REWORDED_MIGRATIONS: &[(i64, &str)] = &[
    (4, "9f48d1288eaf10cb1577c76a388dae20d672c128b7ef68e107126d1595733f5820c28f26ac1285dee7d74518f2fa1b6b"),
    (5, "59f47999b52f8d6abb0872979c8caee5a41bb8dedf35757d00c26f1d23e6426a95bc4dfc8248d9bc8fc3f2c813c18f7e"),
    (6, "c55bfa02d87b7fa80b3490ab66b8fd2e52b0f218139a0d353872323375ac4a7729ceb1e03f47a8ab4533d36d5e039881"),
    (7, "0e6f8039917d6807eeaa2bf30e93fd9181a59aefa93cfc9b93b5c537bdf906ab1b31f90e2bb507abf30d81fef3548ca6"),
];

/// Bytes from hex digits (the checksums above).
pub(super) fn hex_bytes(hex: &str) -> Vec<u8> {
    (0..hex.len() / 2)
        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).expect("hex digits"))
        .collect()
}

impl Store {
    pub(super) async fn open_with(path: &Path, create: bool) -> Result<Store, StoreError> {
        let exists = non_empty_file(path)?;
        if exists {
            check_existing(path).await?;
        } else if create {
            create_new(path).await?;
        } else {
            return Err(no_such_store(path));
        }
        // No journal_mode here: a store is made in WAL mode before it is linked into place
        // (`create_new`), and switching a file into WAL needs an exclusive lock that SQLite's busy
        // timeout cannot wait for, so a pool that asked for it failed with "database is locked"
        // whenever another process held the new store open (two runners starting on one store).
        let store = Store::connect(path, false).await?;
        store.ensure_wal().await?;
        store.reword_migrations().await?;
        // Processes opening a store that lacks a migration at the same moment race to apply it
        // (SQLite's migrator takes no lock): the loser's transaction fails on the version row the
        // winner committed and is rolled back whole, and a second pass finds it applied (a test
        // opens one old store from four processes at once).
        let mut attempt = 0;
        loop {
            match MIGRATOR.run(&store.pool).await {
                Ok(()) => break,
                Err(sqlx::migrate::MigrateError::VersionMissing(v)) => {
                    return Err(StoreError::TooNew {
                        path: path.into(),
                        why: format!("it has migration {v}, which this build does not know"),
                    })
                }
                Err(
                    sqlx::migrate::MigrateError::Execute(_)
                    | sqlx::migrate::MigrateError::ExecuteMigration(..),
                ) if attempt < 5 => {
                    attempt += 1;
                    tokio::time::sleep(std::time::Duration::from_millis(20 << attempt)).await;
                }
                Err(other) => {
                    return Err(StoreError::Io {
                        path: path.into(),
                        why: format!("applying the schema: {other}"),
                    })
                }
            }
        }
        store.upgrade_scenes().await?;
        Ok(store)
    }

    /// A pool of connections to an existing store file, read-only or not; nothing checked or
    /// changed.
    async fn connect(path: &Path, read_only: bool) -> Result<Store, StoreError> {
        let opts = base_options(path)
            .read_only(read_only)
            .create_if_missing(false);
        let pool = SqlitePoolOptions::new()
            .max_connections(4)
            .acquire_timeout(BUSY_TIMEOUT)
            .connect_with(opts)
            .await
            .map_err(|source| StoreError::Db {
                path: path.into(),
                context: "open",
                source,
            })?;
        Ok(Store {
            pool,
            path: path.into(),
            _copy: None,
        })
    }

    /// [`Store::open_read`]: read-only connections to a store of this build's schema, or a
    /// migrated copy of an older one.
    pub(super) async fn open_read_with(path: &Path) -> Result<Store, StoreError> {
        if !non_empty_file(path)? {
            return Err(no_such_store(path));
        }
        check_existing(path).await?;
        let store = Store::connect(path, true).await?;
        let applied: Vec<i64> =
            sqlx::query("SELECT version FROM _sqlx_migrations WHERE success = 1")
                .fetch_all(&store.pool)
                .await
                .map_err(store.db("open"))?
                .iter()
                .map(|r| r.get(0))
                .collect();
        if let Some(v) = applied
            .iter()
            .find(|&&v| MIGRATOR.iter().all(|m| m.version != v))
        {
            store.close().await;
            return Err(StoreError::TooNew {
                path: path.into(),
                why: format!("it has migration {v}, which this build does not know"),
            });
        }
        let upgrade: Option<i64> = sqlx::query("SELECT 1 FROM meta WHERE key = 'upgrade_scenes'")
            .fetch_optional(&store.pool)
            .await
            .map_err(store.db("open"))?
            .map(|r| r.get(0));
        let current = MIGRATOR.iter().all(|m| applied.contains(&m.version));
        if current && upgrade.is_none() {
            return Ok(store);
        }
        // Older than this build: read a copy brought up to date, and leave the file as it is
        // (the next `sweep run` or `resume` on it migrates it in place).
        let dir = tempfile::tempdir().map_err(|e| StoreError::Io {
            path: path.into(),
            why: format!("making a folder for a migrated copy: {e}"),
        })?;
        let copy = dir.path().join("store.db");
        let into = sqlx::query("VACUUM INTO ?")
            .bind(copy.to_string_lossy().into_owned())
            .execute(&store.pool)
            .await
            .map_err(store.db("copy for reading"));
        store.close().await;
        into?;
        let mut read = Store::open_with(&copy, false).await?;
        tracing::info!(
            "{}: a store of an older pfrac, read through a migrated copy and left as it is",
            path.display()
        );
        read.path = path.into();
        read._copy = Some(std::sync::Arc::new(dir));
        Ok(read)
    }

    /// Brings the checksums of migrations whose comments were reworded to their current text's,
    /// before the migrator compares them: sqlx checksums each migration's SQL text and refuses a
    /// store that applied a text with another checksum, so without this every store that
    /// applied the old text would be refused. Only a checksum of a known old text
    /// ([`REWORDED_MIGRATIONS`]) is replaced: a migration applied from any other text is still
    /// refused by the migrator.
    async fn reword_migrations(&self) -> Result<(), StoreError> {
        let applied: Option<i64> = sqlx::query(
            "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = '_sqlx_migrations'",
        )
        .fetch_optional(&self.pool)
        .await
        .map_err(self.db("open"))?
        .map(|r| r.get(0));
        if applied.is_none() {
            return Ok(());
        }
        // A store of a newer pfrac is the migrator's to refuse, untouched.
        let newest: i64 = sqlx::query("SELECT COALESCE(MAX(version), 0) FROM _sqlx_migrations")
            .fetch_one(&self.pool)
            .await
            .map_err(self.db("open"))?
            .get(0);
        if MIGRATOR.iter().all(|m| m.version < newest) {
            return Ok(());
        }
        for &(version, old) in REWORDED_MIGRATIONS {
            let Some(now) = MIGRATOR.iter().find(|m| m.version == version) else {
                continue;
            };
            let old = hex_bytes(old);
            if *now.checksum == old[..] {
                continue;
            }
            sqlx::query(
                "UPDATE _sqlx_migrations SET checksum = ? WHERE version = ? AND checksum = ?",
            )
            .bind(&*now.checksum)
            .bind(version)
            .bind(&old)
            .execute(&self.pool)
            .await
            .map_err(self.db("open"))?;
        }
        Ok(())
    }

    /// Puts a store found in another journal mode (a rollback-journal copy, say: every store a
    /// pfrac made is in WAL) into WAL mode, retrying while another process holds it open: the
    /// switch takes an exclusive lock that the busy timeout does not wait for. A store already in
    /// WAL costs one pragma.
    async fn ensure_wal(&self) -> Result<(), StoreError> {
        let mode = |r: sqlx::sqlite::SqliteRow| r.get::<String, _>(0).to_ascii_lowercase();
        let deadline = std::time::Instant::now() + BUSY_TIMEOUT;
        loop {
            let now = sqlx::query("PRAGMA journal_mode")
                .fetch_one(&self.pool)
                .await
                .map(mode)
                .map_err(self.db("open"))?;
            if now == "wal" {
                return Ok(());
            }
            match sqlx::query("PRAGMA journal_mode = WAL")
                .fetch_one(&self.pool)
                .await
                .map(mode)
            {
                Ok(m) if m == "wal" => return Ok(()),
                // Another connection held a lock (SQLite answers the old mode, or busy).
                Ok(_) | Err(_) if std::time::Instant::now() < deadline => {
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                }
                Ok(m) => {
                    return Err(StoreError::Io {
                        path: self.path.clone(),
                        why: format!("could not put the store into WAL mode (it stayed {m})"),
                    })
                }
                Err(e) => return Err(self.db("open")(e)),
            }
        }
    }

    /// Brings every stored scene to this build's canonical form ([`Scene::upgrade_canonical`]) and
    /// re-keys its job: a key that stored forms of before left out takes the value it meant
    /// there (the table [`CHANGED_DEFAULTS`]: sliding grips, no stop after a split or at a grip,
    /// SVK's bare law, neo-Hookean's Gauss points). Their keys become blake3 of the job's own
    /// `solver_version` and the upgraded form, the key a campaign file that gives the old value
    /// (`grips = "sliding"`, ...) expands to, so such a campaign resumes; the same file without
    /// the key now means the new default and is refused as changed
    /// ([`StoreError::CampaignChanged`] says why). It runs once per migration of the table's:
    /// each leaves `meta.upgrade_scenes`, deleted in the same transaction, so a store without
    /// that row is only read one row of. A re-keyed job's checkpoint in [`checkpoint_dir`] is
    /// renamed to its new key inside the transaction (no runner can claim the job meanwhile), so
    /// an interrupted job resumes where it was. Returns the jobs re-keyed.
    pub async fn upgrade_scenes(&self) -> Result<usize, StoreError> {
        const PENDING: &str = "SELECT 1 FROM meta WHERE key = 'upgrade_scenes'";
        let pending = sqlx::query(PENDING)
            .fetch_optional(&self.pool)
            .await
            .map_err(self.db("upgrade scenes"))?;
        if pending.is_none() {
            return Ok(0);
        }
        // The forms that lack one of the keys stored forms of before left out; which of them
        // hold it is the table's to say (upgrade_canonical leaves the others unchanged).
        let lacking: Vec<String> = CHANGED_DEFAULTS
            .iter()
            .filter(|c| c.migration.is_some())
            .map(|c| format!("scene_json NOT LIKE '%\"{}\":%'", c.leaf()))
            .collect();
        let old = format!(
            "SELECT id, scene_json, solver_version, key FROM jobs WHERE {}",
            lacking.join(" OR ")
        );
        let mut tx = self
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(self.db("upgrade scenes"))?;
        let rows = sqlx::query(&old)
            .fetch_all(&mut *tx)
            .await
            .map_err(self.db("upgrade scenes"))?;
        let ck = checkpoint_dir(&self.path);
        let (mut upgraded, mut moved) = (0, 0);
        for r in &rows {
            let (id, old, version): (i64, String, String) = (r.get(0), r.get(1), r.get(2));
            let old_key: String = r.get(3);
            let new = Scene::upgrade_canonical(&old);
            if new == old {
                continue;
            }
            upgraded += 1;
            let key = JobKey::of_canonical(&new, &version);
            if key.0 != old_key
                && rekey_checkpoint(
                    &ck.join(format!("{old_key}.pfck")),
                    &ck.join(format!("{}.pfck", key.0)),
                )?
            {
                moved += 1;
            }
            sqlx::query("UPDATE jobs SET scene_json = ?, key = ? WHERE id = ?")
                .bind(&new)
                .bind(&key.0)
                .bind(id)
                .execute(&mut *tx)
                .await
                .map_err(self.db("upgrade scenes"))?;
        }
        sqlx::query("DELETE FROM meta WHERE key = 'upgrade_scenes'")
            .execute(&mut *tx)
            .await
            .map_err(self.db("upgrade scenes"))?;
        tx.commit().await.map_err(self.db("upgrade scenes"))?;
        if upgraded > 0 {
            let meant: Vec<String> = CHANGED_DEFAULTS
                .iter()
                .filter(|c| c.migration.is_some())
                .map(|c| format!("{} = {}", c.key, c.old))
                .collect();
            tracing::info!(
                "{}: {upgraded} stored scenes brought to this build's form (where a key was left \
                 out, what it meant: {}); {moved} checkpoints renamed to their jobs' new keys",
                self.path.display(),
                meant.join(", ")
            );
        }
        Ok(upgraded)
    }
}

/// Whether `path` is a file with something in it (an empty file counts as no store); a
/// directory or an unreadable path is an error.
fn non_empty_file(path: &Path) -> Result<bool, StoreError> {
    let io = |why: String| StoreError::Io {
        path: path.into(),
        why,
    };
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(io("is a directory".into())),
        Ok(m) => Ok(m.len() > 0),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(io(e.to_string())),
    }
}

/// The error of a command that needs an existing store.
fn no_such_store(path: &Path) -> StoreError {
    StoreError::Io {
        path: path.into(),
        why: "no such store (run `pfrac sweep run` first, or give --db)".into(),
    }
}

pub(super) fn base_options(path: &Path) -> SqliteConnectOptions {
    SqliteConnectOptions::new()
        .filename(path)
        .busy_timeout(BUSY_TIMEOUT)
        .synchronous(SqliteSynchronous::Normal)
        .foreign_keys(true)
}

/// Refuses a file that is not a healthy pfrac store, without writing to it.
pub(super) async fn check_existing(path: &Path) -> Result<(), StoreError> {
    let foreign = |why: String| StoreError::Foreign {
        path: path.into(),
        why,
    };
    let mut head = [0u8; 100];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| StoreError::Io {
            path: path.into(),
            why: e.to_string(),
        })?;
        let mut got = 0;
        while got < head.len() {
            match f.read(&mut head[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) => {
                    return Err(StoreError::Io {
                        path: path.into(),
                        why: e.to_string(),
                    })
                }
            }
        }
        if got < 100 || &head[..16] != b"SQLite format 3\0" {
            return Err(foreign("not an SQLite database".into()));
        }
    }
    let app_id = i32::from_be_bytes([head[68], head[69], head[70], head[71]]);
    if app_id != APPLICATION_ID {
        return Err(foreign(if app_id == 0 {
            "an SQLite database without pfrac's application_id; another program's".into()
        } else {
            format!("an SQLite database of another program (application_id {app_id:#x})")
        }));
    }
    let opts = base_options(path).read_only(true).create_if_missing(false);
    let mut conn = sqlx::SqliteConnection::connect_with(&opts)
        .await
        .map_err(|e| StoreError::Corrupt {
            path: path.into(),
            why: e.to_string(),
        })?;
    let check: Result<String, sqlx::Error> = sqlx::query("PRAGMA quick_check(1)")
        .fetch_one(&mut conn)
        .await
        .map(|r| r.get(0));
    match check {
        Ok(s) if s == "ok" => {}
        Ok(s) => {
            return Err(StoreError::Corrupt {
                path: path.into(),
                why: s,
            })
        }
        Err(e) => {
            return Err(StoreError::Corrupt {
                path: path.into(),
                why: e.to_string(),
            })
        }
    }
    let meta: Result<Option<String>, sqlx::Error> =
        sqlx::query("SELECT value FROM meta WHERE key = 'format_version'")
            .fetch_optional(&mut conn)
            .await
            .map(|r| r.map(|r| r.get(0)));
    let _ = conn.close().await;
    match meta {
        Ok(Some(v)) => match v.parse::<u32>() {
            Ok(n) if n <= FORMAT_VERSION => Ok(()),
            _ => Err(StoreError::TooNew {
                path: path.into(),
                why: format!("format_version {v}; this build reads up to {FORMAT_VERSION}"),
            }),
        },
        Ok(None) | Err(_) => Err(foreign("pfrac's application_id but no meta table".into())),
    }
}

/// Moves a re-keyed job's checkpoint `from` its old key's name `to` its new one, unless there is
/// none or the new name is taken; whether it moved.
pub(crate) fn rekey_checkpoint(from: &Path, to: &Path) -> Result<bool, StoreError> {
    if !from.exists() || to.exists() {
        return Ok(false);
    }
    std::fs::rename(from, to).map_err(|e| StoreError::Io {
        path: from.to_path_buf(),
        why: format!("renaming the checkpoint to its job's new key: {e}"),
    })?;
    Ok(true)
}

/// What a campaign file written before a default changed needs to resume its stored jobs: for
/// each changed default ([`CHANGED_DEFAULTS`]) whose old value a stored job holds and none of the
/// file's jobs does, the line that names the key to add.
pub(super) async fn changed_defaults(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    campaign_id: i64,
    jobs: &[Job],
) -> Vec<String> {
    let forms: Vec<Value> = jobs
        .iter()
        .map(|j| serde_json::from_str(&j.scene.canonical_json()).unwrap_or(Value::Null))
        .collect();
    let mut hints = Vec::new();
    for c in CHANGED_DEFAULTS {
        let old = c.old_value();
        let file_has_old = forms
            .iter()
            .filter_map(Value::as_object)
            .any(|f| c.value_in(f) == Some(&old));
        if file_has_old {
            continue;
        }
        let [last, inner] = c.old_patterns();
        let stored_old: Option<i64> = sqlx::query(
            "SELECT 1 FROM jobs WHERE campaign_id = ? AND (scene_json LIKE ? OR scene_json LIKE ?) \
             LIMIT 1",
        )
        .bind(campaign_id)
        .bind(last)
        .bind(inner)
        .fetch_optional(&mut **tx)
        .await
        .ok()
        .flatten()
        .map(|r| r.get(0));
        if stored_old.is_some() {
            hints.push(c.hint());
        }
    }
    hints
}

/// Creates a store at a temporary name beside `path`, in WAL mode and checkpointed, then links it
/// into place only if nothing is there yet: two processes creating the same store at once end up
/// sharing one, and neither has to switch its journal mode under the other.
pub(super) async fn create_new(path: &Path) -> Result<(), StoreError> {
    let io = |why: String| StoreError::Io {
        path: path.into(),
        why,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io(e.to_string()))?;
    }
    let tmp = temp_beside(path, "new");
    let _ = std::fs::remove_file(&tmp);
    {
        let opts = base_options(&tmp)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal);
        let mut conn = sqlx::SqliteConnection::connect_with(&opts)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        sqlx::query(&format!("PRAGMA application_id = {APPLICATION_ID}"))
            .execute(&mut conn)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        MIGRATOR
            .run(&mut conn)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        // Everything into the main file before it is linked: the link carries no -wal beside it.
        sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
            .execute(&mut conn)
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
        conn.close()
            .await
            .map_err(|e| io(format!("creating: {e}")))?;
    }
    let linked = std::fs::hard_link(&tmp, path);
    remove_db_files(&tmp);
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => check_existing(path).await,
        Err(e) => Err(io(format!("creating: {e}"))),
    }
}

/// A name beside `path` for this process's temporary database: `.NAME.TAG-PID`.
pub(super) fn temp_beside(path: &Path, tag: &str) -> PathBuf {
    path.with_file_name(format!(
        ".{}.{tag}-{}",
        path.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        std::process::id()
    ))
}

/// Removes a database file and its `-wal`, `-shm` and `-journal`, where they are.
pub(super) fn remove_db_files(path: &Path) {
    for suffix in ["", "-wal", "-shm", "-journal"] {
        let mut name = path.as_os_str().to_os_string();
        name.push(suffix);
        let _ = std::fs::remove_file(name);
    }
}

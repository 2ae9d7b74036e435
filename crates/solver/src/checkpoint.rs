//! Checkpoints: the full state of a run in progress — fields, clock, treadmill shift, the
//! stepper's time-step state, the tip log, the energy ledger, the counters and every observer's
//! state — as a versioned binary file with a blake3 checksum, written atomically. A run resumed
//! from one continues bit for bit as if it had never stopped.
//!
//! Layout: `PFRACCKP` magic, u32 format version, u64 body length, body, 32-byte blake3 of the
//! body. The body starts with the scene's canonical JSON and the solver version; a checkpoint of
//! another scene or version is refused, never loaded.
//!
//! The body is written value by value with [`Writer`] and read back with [`Reader`] rather than by
//! serde with a binary format (bincode, postcard, rmp), for these reasons:
//! - **Observers are trait objects.** Each `Box<dyn Observer>` saves and loads its own state, in
//!   the scene's order of observers; serde cannot serialise a `dyn` without a registry of
//!   concrete types (typetag), and every observer would still need its state split out into a
//!   serialisable struct. The hand-off stays one `save`/`load` pair per observer.
//! - **Fields are read in place.** [`Reader::f64s_into`] fills the state's preallocated field
//!   arrays (u, p, φ and the mass: six arrays of nx·ny values, nearly all of the file) straight
//!   from the bytes and checks their length against the grid; a serde format builds a `Vec` per
//!   field first.
//! - **The layout is ours.** It is little-endian u64/f64 bits with u64 lengths, fixed by this
//!   file and [`CHECKPOINT_VERSION`]; a crate's encoding can change between its major versions
//!   (bincode's did from 1 to 2), which would make old checkpoints unreadable without a version
//!   of our own bump. Fixed-width integers also make it the size bincode's would be; postcard's
//!   varints save nothing on f64 bits.
//! - **Integrity is outside the encoding.** The magic, version, length and blake3 checksum
//!   ([`seal`], [`unseal`]) would be the same with any of them.

use thiserror::Error;

/// The checkpoint format version.
pub const CHECKPOINT_VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"PFRACCKP";

#[derive(Debug, Error, PartialEq)]
pub enum CheckpointError {
    #[error("not a pfrac checkpoint")]
    NotACheckpoint,
    #[error("checkpoint format version {0}, this build reads {CHECKPOINT_VERSION}")]
    Version(u32),
    #[error("checkpoint is truncated or corrupt (checksum mismatch)")]
    Corrupt,
    /// The keys whose values differ, `key: checkpoint → this run`.
    #[error("checkpoint is of another scene ({0})")]
    OtherScene(String),
    #[error(
        "checkpoint was written by a solver whose results are those of version {0}; this one's are {1}'s"
    )]
    OtherSolver(String, String),
    #[error("checkpoint does not fit this scene: {0}")]
    Shape(String),
}

/// Appends little-endian values to a byte buffer.
#[derive(Default)]
pub struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        self.buf.reserve(v.len() * 8);
        for x in v {
            self.buf.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
}

/// Reads what a [`Writer`] wrote, failing on truncation.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], CheckpointError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.buf.len())
            .ok_or(CheckpointError::Corrupt)?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u64(&mut self) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    pub fn f64(&mut self) -> Result<f64, CheckpointError> {
        Ok(f64::from_bits(self.u64()?))
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], CheckpointError> {
        let n = self.u64()? as usize;
        self.take(n)
    }
    pub fn str(&mut self) -> Result<String, CheckpointError> {
        String::from_utf8(self.bytes()?.to_vec()).map_err(|_| CheckpointError::Corrupt)
    }
    pub fn f64s_into(&mut self, out: &mut [f64]) -> Result<(), CheckpointError> {
        let n = self.u64()? as usize;
        if n != out.len() {
            return Err(CheckpointError::Shape(format!(
                "field of {n} values, grid has {}",
                out.len()
            )));
        }
        let raw = self.take(n * 8)?;
        for (o, c) in out.iter_mut().zip(raw.chunks_exact(8)) {
            *o = f64::from_bits(u64::from_le_bytes(c.try_into().expect("8 bytes")));
        }
        Ok(())
    }
}

/// Wraps a body into the file format.
pub fn seal(body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 52);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
    out.extend_from_slice(blake3::hash(body).as_bytes());
    out
}

/// Checks magic, version and checksum; returns the body.
pub fn unseal(file: &[u8]) -> Result<&[u8], CheckpointError> {
    body_head(file)?;
    let n = u64::from_le_bytes(file[12..20].try_into().expect("8 bytes")) as usize;
    if file.len() != 20 + n + 32 {
        return Err(CheckpointError::Corrupt);
    }
    let body = &file[20..20 + n];
    if blake3::hash(body).as_bytes() != &file[20 + n..] {
        return Err(CheckpointError::Corrupt);
    }
    Ok(body)
}

/// The start of a checkpoint's body from the start of its file (`file_head`, any length), with
/// magic and version checked but not the checksum, which needs the whole file: for a glance at
/// a running job's clock ([`crate::checkpoint_clock`]), never for restoring.
pub fn body_head(file_head: &[u8]) -> Result<&[u8], CheckpointError> {
    if file_head.len() < 20 || &file_head[..8] != MAGIC {
        return Err(CheckpointError::NotACheckpoint);
    }
    let version = u32::from_le_bytes(file_head[8..12].try_into().expect("4 bytes"));
    if version != CHECKPOINT_VERSION {
        return Err(CheckpointError::Version(version));
    }
    Ok(&file_head[20..])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sealed_bodies_round_trip_and_any_flipped_byte_is_caught() {
        let mut w = Writer::default();
        w.f64(f64::NAN);
        w.f64(f64::INFINITY);
        w.str("scene");
        w.f64s(&[1.0, -0.0, 1e-300]);
        let file = seal(&w.buf);
        let body = unseal(&file).unwrap();
        let mut r = Reader::new(body);
        assert!(r.f64().unwrap().is_nan());
        assert_eq!(r.f64().unwrap(), f64::INFINITY);
        assert_eq!(r.str().unwrap(), "scene");
        let mut v = [0.0; 3];
        r.f64s_into(&mut v).unwrap();
        assert_eq!(v[1].to_bits(), (-0.0f64).to_bits());
        for k in [0, 9, 25, file.len() - 1] {
            let mut bad = file.clone();
            bad[k] ^= 1;
            assert!(unseal(&bad).is_err(), "flip at {k} not caught");
        }
        assert_eq!(
            unseal(&file[..file.len() - 3]),
            Err(CheckpointError::Corrupt)
        );
    }
}

//! Saving and loading models: one container format for every model.
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `EERLMDL\0` |
//! | 2 | container version (1) |
//! | 2 | schema version of the model type |
//! | 2 | length `k` of the kind name |
//! | k | kind name, UTF-8 (for example `rl-core/LinearQ`) |
//! | 8 | payload length `n` |
//! | n | payload: bincode 2 (standard configuration) of the model via serde |
//! | 4 | CRC-32 (ISO-HDLC, the zlib/PNG one) of every byte before it |
//!
//! The checksum covers the header too, so a flipped bit anywhere is caught;
//! a short or over-long file is reported as such before decoding. Decoding
//! goes through each model's validating `Deserialize`, so a file that passes
//! the checksum still cannot produce an invalid model. Files are written
//! atomically: to a temporary file in the same directory, synced, then
//! renamed over the target.
//!
//! ```
//! use rl_core::persist;
//! use rl_core::value::LinearQ;
//!
//! let q = LinearQ::from_weights(2, 2, vec![0.5, -1.0, 2.0, 0.0])?;
//! let bytes = persist::to_bytes(&q)?;
//! assert_eq!(persist::from_bytes::<LinearQ>(&bytes)?, q);
//! let mut bad = bytes.clone();
//! bad[30] ^= 0x10;
//! assert!(persist::from_bytes::<LinearQ>(&bad).is_err());
//! assert!(persist::from_bytes::<LinearQ>(&bytes[..bytes.len() - 1]).is_err());
//! # Ok::<(), rl_core::RlError>(())
//! ```

use crate::error::PersistError;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::io::Write;
use std::path::Path;

/// The magic number that starts every model file.
pub const MAGIC: [u8; 8] = *b"EERLMDL\0";
/// The container version this build writes and reads.
pub const CONTAINER_VERSION: u16 = 1;

const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The least a load may allocate for structures whose size the file only
/// declares (a trace table for `len` weights, a priority tree for
/// `capacity` slots), beyond what the file's bytes hold: 256 MiB.
pub const DECLARED_ALLOCATION_FLOOR: u64 = 256 << 20;

/// Per byte of the file, a load may allocate this many bytes more for
/// declared sizes (so a large, real model always loads).
pub const DECLARED_ALLOCATION_PER_BYTE: u64 = 64;

/// The budget of a load of a file of `len` bytes: the larger of
/// [`DECLARED_ALLOCATION_FLOOR`] and [`DECLARED_ALLOCATION_PER_BYTE`] times
/// `len`.
///
/// ```
/// use rl_core::persist::{DECLARED_ALLOCATION_FLOOR, default_budget};
/// assert_eq!(default_budget(97), DECLARED_ALLOCATION_FLOOR);
/// assert_eq!(default_budget(1 << 30), 64 << 30);
/// ```
pub fn default_budget(len: usize) -> u64 {
    DECLARED_ALLOCATION_FLOOR.max(DECLARED_ALLOCATION_PER_BYTE.saturating_mul(len as u64))
}

thread_local! {
    /// The allocation budget of the load running on this thread, if any,
    /// and the first refusal.
    static BUDGET: std::cell::Cell<Option<u64>> = const { std::cell::Cell::new(None) };
    static REFUSED: std::cell::RefCell<Option<(String, u64, u64)>> =
        const { std::cell::RefCell::new(None) };
}

/// A declared size that would exceed the load's allocation budget.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} would need {requested} bytes; this load may allocate {remaining} more")]
pub struct AllocationRefused {
    /// What was to be allocated.
    pub what: String,
    /// Bytes asked for.
    pub requested: u64,
    /// Bytes left in the budget.
    pub remaining: u64,
}

/// Claims `bytes` of the running load's allocation budget for `what`,
/// before a `Deserialize` implementation allocates a structure whose size
/// the file declares but does not hold (every length read from a file is
/// checked before use). Outside a load ([`from_bytes`], [`load`] and their
/// `_with_budget` forms) every claim succeeds.
///
/// ```
/// use rl_core::persist::claim_allocation;
/// assert!(claim_allocation("a table", 1 << 40).is_ok()); // no load running
/// ```
pub fn claim_allocation(what: &str, bytes: u64) -> Result<(), AllocationRefused> {
    BUDGET.with(|b| match b.get() {
        None => Ok(()),
        Some(remaining) if bytes <= remaining => {
            b.set(Some(remaining - bytes));
            Ok(())
        }
        Some(remaining) => {
            let refused = AllocationRefused {
                what: what.to_string(),
                requested: bytes,
                remaining,
            };
            REFUSED.with(|r| {
                r.borrow_mut()
                    .get_or_insert((refused.what.clone(), bytes, remaining));
            });
            Err(refused)
        }
    })
}

/// Restores the previous budget when a load ends, however it ends.
struct BudgetGuard(Option<u64>);

impl BudgetGuard {
    fn set(budget: u64) -> Self {
        REFUSED.with(|r| r.borrow_mut().take());
        BudgetGuard(BUDGET.with(|b| b.replace(Some(budget))))
    }
}

impl Drop for BudgetGuard {
    fn drop(&mut self) {
        BUDGET.with(|b| b.set(self.0));
    }
}

/// A model that can be saved in the container format.
///
/// `KIND` names the type in the file, so loading a file as the wrong model is
/// a clear error; `SCHEMA` is bumped whenever the serialised form changes.
///
/// A model of your own (its `Deserialize` is where its invariants are
/// checked):
///
/// ```
/// use rl_core::persist::{self, Persist};
/// use serde::{Deserialize, Serialize};
///
/// #[derive(Debug, PartialEq, Serialize, Deserialize)]
/// struct Counts { visits: Vec<u64> }
/// impl Persist for Counts {
///     const KIND: &'static str = "my-crate/Counts";
///     const SCHEMA: u16 = 1;
/// }
/// let c = Counts { visits: vec![3, 0, 7] };
/// let bytes = persist::to_bytes(&c)?;
/// assert_eq!(persist::from_bytes::<Counts>(&bytes)?, c);
/// // Loading it as another kind of model is a clear error.
/// assert!(persist::from_bytes::<rl_core::LinearQ>(&bytes).is_err());
/// # Ok::<(), rl_core::PersistError>(())
/// ```
pub trait Persist: Serialize + DeserializeOwned {
    /// A stable name for the model type, such as `rl-core/LinearQ`.
    const KIND: &'static str;
    /// The version of this type's serialised form.
    const SCHEMA: u16;
}

impl Persist for crate::value::LinearQ {
    const KIND: &'static str = "rl-core/LinearQ";
    const SCHEMA: u16 = 1;
}

impl Persist for crate::learner::QLambda {
    const KIND: &'static str = "rl-core/QLambda";
    const SCHEMA: u16 = 1;
}

impl Persist for crate::learner::QLearning {
    const KIND: &'static str = "rl-core/QLearning";
    const SCHEMA: u16 = 1;
}

impl<T: Serialize + DeserializeOwned> Persist for crate::horde::Horde<T> {
    const KIND: &'static str = "rl-core/Horde";
    const SCHEMA: u16 = 1;
}

impl<T: Serialize + DeserializeOwned> Persist for crate::batch_horde::BatchHorde<T> {
    const KIND: &'static str = "rl-core/BatchHorde";
    const SCHEMA: u16 = 1;
}

fn bincode_config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Encodes `model` in the container format.
///
/// ```
/// use rl_core::persist::{self, CONTAINER_VERSION, MAGIC};
/// use rl_core::value::LinearQ;
/// let bytes = persist::to_bytes(&LinearQ::zeros(2, 3)?)?;
/// assert_eq!(&bytes[..8], &MAGIC);
/// assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), CONTAINER_VERSION);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn to_bytes<T: Persist>(model: &T) -> Result<Vec<u8>, PersistError> {
    let payload = bincode::serde::encode_to_vec(model, bincode_config())
        .map_err(|e| PersistError::Encode(e.to_string()))?;
    let kind = T::KIND.as_bytes();
    let kind_len =
        u16::try_from(kind.len()).map_err(|_| PersistError::Encode("kind name too long".into()))?;
    let mut out = Vec::with_capacity(MAGIC.len() + 14 + kind.len() + payload.len() + 4);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&CONTAINER_VERSION.to_le_bytes());
    out.extend_from_slice(&T::SCHEMA.to_le_bytes());
    out.extend_from_slice(&kind_len.to_le_bytes());
    out.extend_from_slice(kind);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let crc = CRC32.checksum(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

/// A little-endian reader that reports truncation instead of panicking.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], PersistError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        match end {
            Some(end) => {
                let s = &self.bytes[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(PersistError::Truncated {
                expected: self.pos.saturating_add(n),
                actual: self.bytes.len(),
            }),
        }
    }

    fn u16(&mut self) -> Result<u16, PersistError> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }

    fn u64(&mut self) -> Result<u64, PersistError> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
}

/// Decodes a model from the container format, checking magic, version,
/// length, checksum and kind, then the model's own invariants.
///
/// ```
/// use rl_core::PersistError;
/// use rl_core::learner::{QLambda, QLambdaParams};
/// use rl_core::persist;
/// use rl_core::value::LinearQ;
///
/// let q = LinearQ::zeros(2, 3)?;
/// let learner = QLambda::new(QLambdaParams::new(0.3, 0.9, 0.9)?, &q);
/// let bytes = persist::to_bytes(&learner)?;
/// assert_eq!(persist::from_bytes::<QLambda>(&bytes)?, learner);
/// let wrong = persist::from_bytes::<LinearQ>(&bytes).unwrap_err();
/// assert!(matches!(wrong, PersistError::WrongKind { .. }));
/// assert!(matches!(persist::from_bytes::<QLambda>(b"not a model"), Err(PersistError::BadMagic)));
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn from_bytes<T: Persist>(bytes: &[u8]) -> Result<T, PersistError> {
    from_bytes_with_budget(bytes, default_budget(bytes.len()))
}

/// [`from_bytes`] with an explicit budget for the structures the file
/// declares but does not hold (see [`claim_allocation`]): for a model
/// larger than the default allows, or to load untrusted files under a
/// tighter bound. A declared size over the budget is a
/// [`PersistError::AllocationLimit`], never an allocation.
///
/// ```
/// use rl_core::PersistError;
/// use rl_core::learner::{QLambda, QLambdaParams};
/// use rl_core::persist;
/// use rl_core::value::LinearQ;
///
/// let q = LinearQ::zeros(4, 1000)?; // 4000 weights: a 16 kB trace table
/// let learner = QLambda::new(QLambdaParams::new(0.3, 0.9, 0.9)?, &q);
/// let bytes = persist::to_bytes(&learner)?;
/// assert!(persist::from_bytes_with_budget::<QLambda>(&bytes, 1 << 20).is_ok());
/// let e = persist::from_bytes_with_budget::<QLambda>(&bytes, 1000).unwrap_err();
/// assert!(matches!(e, PersistError::AllocationLimit { .. }));
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn from_bytes_with_budget<T: Persist>(bytes: &[u8], budget: u64) -> Result<T, PersistError> {
    let mut r = Reader { bytes, pos: 0 };
    if r.take(MAGIC.len()).map_err(|_| PersistError::BadMagic)? != MAGIC {
        return Err(PersistError::BadMagic);
    }
    let version = r.u16()?;
    if version != CONTAINER_VERSION {
        return Err(PersistError::UnsupportedVersion {
            found: version,
            supported: CONTAINER_VERSION,
        });
    }
    let schema = r.u16()?;
    let kind_len = r.u16()? as usize;
    let kind = r.take(kind_len)?;
    let payload_len = usize::try_from(r.u64()?).unwrap_or(usize::MAX);
    let payload = r.take(payload_len)?;
    let body_end = r.pos;
    let stored = r.take(4)?;
    let stored = u32::from_le_bytes([stored[0], stored[1], stored[2], stored[3]]);
    if r.pos != bytes.len() {
        return Err(PersistError::TrailingBytes {
            extra: bytes.len() - r.pos,
        });
    }
    let computed = CRC32.checksum(&bytes[..body_end]);
    if stored != computed {
        return Err(PersistError::Checksum { stored, computed });
    }
    if kind != T::KIND.as_bytes() || schema != T::SCHEMA {
        return Err(PersistError::WrongKind {
            found: String::from_utf8_lossy(kind).into_owned(),
            found_schema: schema,
            expected: T::KIND,
            expected_schema: T::SCHEMA,
        });
    }
    let decoded = {
        let _budget = BudgetGuard::set(budget);
        bincode::serde::decode_from_slice(payload, bincode_config())
    };
    let (model, used): (T, usize) =
        decoded.map_err(|e| match REFUSED.with(|r| r.borrow_mut().take()) {
            Some((what, requested, remaining)) => PersistError::AllocationLimit {
                what,
                requested,
                remaining,
            },
            None => PersistError::Decode(e.to_string()),
        })?;
    if used != payload.len() {
        return Err(PersistError::Decode(format!(
            "{} unused payload bytes",
            payload.len() - used
        )));
    }
    Ok(model)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same
/// directory, synced to disk, then renamed over `path`. A crash leaves
/// either the old file or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PersistError> {
    let io = |source| PersistError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| io(std::io::Error::other("path has no file name")))?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".{}.tmp", std::process::id()));
    let tmp = dir.join(tmp_name);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        // Make the rename itself durable where the platform allows it.
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Saves `model` to `path` atomically in the container format.
///
/// ```
/// use rl_core::persist;
/// use rl_core::value::LinearQ;
///
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("q.eerl");
/// let q = LinearQ::from_weights(2, 1, vec![1.5, -2.0])?;
/// persist::save(&path, &q)?;
/// assert_eq!(persist::load::<LinearQ>(&path)?, q);
/// // A missing file is an i/o error naming the path.
/// let e = persist::load::<LinearQ>(dir.path().join("missing")).unwrap_err();
/// assert!(e.to_string().contains("missing"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn save<T: Persist>(path: impl AsRef<Path>, model: &T) -> Result<(), PersistError> {
    write_atomic(path.as_ref(), &to_bytes(model)?)
}

/// Loads a model saved by [`save`].
pub fn load<T: Persist>(path: impl AsRef<Path>) -> Result<T, PersistError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| PersistError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    from_bytes(&bytes)
}

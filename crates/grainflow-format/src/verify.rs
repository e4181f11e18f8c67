//! Verifying a recording end to end, and naming what is damaged.
//!
//! Opening a recording reads its summary (or scans its records) but decodes no chunk, so a
//! flipped byte inside a chunk shows only when that chunk is read. [`Recording::verify`]
//! reads every chunk — length, zstd decompression, chunk CRC, every message — and the CRC of
//! the whole data section stored in the DataEnd record, and lists each damaged chunk with the
//! steps it held and its byte offset. Readers can then skip exactly those chunks
//! ([`Recording::skip_damaged`]), saying which steps were lost.

use rayon::prelude::*;

use crate::chunk::ChunkLoc;
use crate::error::{FormatError, Result};
use crate::reader::{Recording, StepRange};

/// A chunk that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DamagedChunk {
    /// Byte offset of the chunk record.
    pub offset: u64,
    /// First and last step (log time) the chunk index says it holds.
    pub steps: (u64, u64),
    /// What is wrong with it.
    pub what: String,
}

impl DamagedChunk {
    pub(crate) fn new(loc: &ChunkLoc, e: &FormatError) -> DamagedChunk {
        let what = match e {
            FormatError::Corrupt { what, .. } => what.clone(),
            other => other.to_string(),
        };
        DamagedChunk {
            offset: loc.offset,
            steps: (loc.first, loc.last),
            what,
        }
    }

    /// Whether `e` says that the bytes of a chunk are damaged (as opposed to an I/O failure
    /// or a question about the range, which skipping would hide).
    pub(crate) fn is_damage(e: &FormatError) -> bool {
        matches!(
            e,
            FormatError::Corrupt { .. } | FormatError::InvalidStep { .. }
        )
    }
}

impl std::fmt::Display for DamagedChunk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "chunk at byte {} (steps {}..={}): {}",
            self.offset, self.steps.0, self.steps.1, self.what
        )
    }
}

/// The data-section CRC of the DataEnd record, checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DataCrc {
    /// The stored CRC equals the CRC of every byte before the DataEnd record.
    Matches,
    /// They differ: some byte of the data section (or the stored CRC) is damaged.
    Mismatch {
        /// The CRC stored in the file.
        stored: u32,
        /// The CRC of the bytes.
        computed: u32,
    },
    /// The writer stored 0 (no CRC).
    NotStored,
    /// No DataEnd record: the file was not closed cleanly.
    Absent,
}

/// What [`Recording::verify`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verification {
    /// Chunks read.
    pub chunks: usize,
    /// The chunks that cannot be read, in file order.
    pub damaged: Vec<DamagedChunk>,
    /// The data-section CRC.
    pub data_crc: DataCrc,
}

impl Verification {
    /// Whether nothing is damaged (a missing DataEnd, i.e. a truncated file, is reported by
    /// the truncation, not here).
    pub fn is_ok(&self) -> bool {
        self.damaged.is_empty() && !matches!(self.data_crc, DataCrc::Mismatch { .. })
    }
}

impl Recording {
    /// Reads every chunk and checks the data-section CRC; see the module documentation.
    /// I/O errors are errors; damage is reported in the result.
    pub fn verify(&self) -> Result<Verification> {
        let results: Vec<Result<Option<DamagedChunk>>> = self
            .chunks
            .par_iter()
            .map(|loc| match self.decode(loc, StepRange::all()) {
                Ok(_) => Ok(None),
                Err(e) if DamagedChunk::is_damage(&e) => Ok(Some(DamagedChunk::new(loc, &e))),
                Err(e) => Err(e),
            })
            .collect();
        let mut damaged = Vec::new();
        for r in results {
            damaged.extend(r?);
        }
        Ok(Verification {
            chunks: self.chunks.len(),
            damaged,
            data_crc: self.data_crc()?,
        })
    }

    fn data_crc(&self) -> Result<DataCrc> {
        let Some(at) = self.data_end else {
            return Ok(DataCrc::Absent);
        };
        let record = crate::chunk::read_at(&self.file, &self.path, at, 13)?;
        let stored = u32::from_le_bytes(record[9..13].try_into().unwrap_or_default());
        if stored == 0 {
            return Ok(DataCrc::NotStored);
        }
        let mut h = crc32fast::Hasher::new();
        let mut pos = 0u64;
        while pos < at {
            let n = (at - pos).min(1 << 20);
            h.update(&crate::chunk::read_at(&self.file, &self.path, pos, n)?);
            pos += n;
        }
        let computed = h.finalize();
        Ok(if computed == stored {
            DataCrc::Matches
        } else {
            DataCrc::Mismatch { stored, computed }
        })
    }
}

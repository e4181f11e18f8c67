//! Low-level access to MCAP records and chunks, with every length checked against the file
//! before anything is allocated.

use std::collections::HashMap;
use std::fs::File;
use std::path::Path;

use mcap::records::op;

use crate::decode::decode_step;
use crate::error::{FormatError, Result};
use crate::proto;
use crate::reader::StepParts;

/// Bytes of an MCAP record prefix: opcode (1) and body length (8).
pub(crate) const RECORD_PREFIX: u64 = 9;
/// Largest uncompressed chunk this reader accepts (a length field above it is corruption).
pub(crate) const MAX_CHUNK_UNCOMPRESSED: u64 = 1 << 30;
/// Largest non-chunk record (schema, channel, summary record) this reader accepts.
pub(crate) const MAX_RECORD: u64 = 64 << 20;

/// Where a chunk record sits in the file and which steps it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ChunkLoc {
    /// Offset of the chunk record's opcode byte.
    pub offset: u64,
    /// Length of the whole record, prefix included.
    pub record_len: u64,
    /// Smallest and largest log_time (step index) of its messages.
    pub first: u64,
    pub last: u64,
    pub compressed: u64,
    pub uncompressed: u64,
}

/// What a channel carries, as far as grainflow is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ChannelKind {
    Run,
    Step,
    Other,
}

/// The schemas and channels declared so far: what is needed to route messages.
#[derive(Debug, Clone, Default)]
pub(crate) struct Catalog {
    /// Schema id → (name, encoding).
    pub schemas: HashMap<u16, (String, String)>,
    /// Channel id → kind.
    pub channels: HashMap<u16, ChannelKind>,
    /// Every channel as (topic, schema name), in declaration order (for error messages).
    pub topics: Vec<(String, String)>,
}

impl Catalog {
    pub fn add_schema(&mut self, id: u16, name: &str, encoding: &str) {
        self.schemas
            .insert(id, (name.to_owned(), encoding.to_owned()));
    }
    pub fn add_channel(&mut self, id: u16, topic: &str, encoding: &str, schema_id: u16) {
        let schema = self
            .schemas
            .get(&schema_id)
            .map(|(n, _)| n.as_str())
            .unwrap_or("");
        let kind = classify(topic, encoding, schema);
        // Summary and first chunk both declare the channels: keep each id once.
        if self.channels.insert(id, kind).is_none() {
            self.topics.push((topic.to_owned(), schema.to_owned()));
        }
    }
}

/// Reads exactly `len` bytes at `offset`, naming the file on error.
pub(crate) fn read_at(file: &File, path: &Path, offset: u64, len: u64) -> Result<Vec<u8>> {
    let mut buf = Vec::new();
    read_into(file, path, offset, len, &mut buf)?;
    Ok(buf)
}

/// [`read_at`] into `buf` (replacing its content, reusing its allocation).
pub(crate) fn read_into(
    file: &File,
    path: &Path,
    offset: u64,
    len: u64,
    buf: &mut Vec<u8>,
) -> Result<()> {
    let len = usize::try_from(len).map_err(|_| FormatError::Corrupt {
        path: path.to_owned(),
        offset,
        what: format!("record length {len} does not fit in memory"),
    })?;
    buf.clear();
    buf.resize(len, 0);
    positioned::read_exact_at(file, buf, offset).map_err(|source| FormatError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Reads at an offset without moving a shared cursor, so that decoding threads can read one
/// `File` at once: `pread` on Unix, `seek_read` on Windows; elsewhere a seek and a read on the
/// handle, serialised by a lock.
mod positioned {
    use std::fs::File;
    use std::io;

    #[cfg(unix)]
    pub(super) fn read_exact_at(file: &File, buf: &mut [u8], offset: u64) -> io::Result<()> {
        std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
    }

    #[cfg(windows)]
    pub(super) fn read_exact_at(
        file: &File,
        mut buf: &mut [u8],
        mut offset: u64,
    ) -> io::Result<()> {
        use std::os::windows::fs::FileExt as _;
        while !buf.is_empty() {
            match file.seek_read(buf, offset) {
                Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
                Ok(n) => {
                    buf = &mut buf[n..];
                    offset += n as u64;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    #[cfg(not(any(unix, windows)))]
    pub(super) fn read_exact_at(file: &File, buf: &mut [u8], offset: u64) -> io::Result<()> {
        use std::io::{Read as _, Seek as _, SeekFrom};
        static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = LOCK
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let mut f = file;
        f.seek(SeekFrom::Start(offset))?;
        f.read_exact(buf)
    }
}

/// Per-thread buffers of [`decode_chunk`]: the chunk record as read and its decompressed
/// records. Chunks are megabytes; fresh buffers for each one cost page faults and zeroing
/// comparable to the decompression itself, so each decoding thread keeps its pair (their size
/// is that of the largest chunk it has read).
#[derive(Default)]
struct ChunkBuffers {
    record: Vec<u8>,
    records: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

thread_local! {
    static BUFFERS: std::cell::RefCell<ChunkBuffers> = std::cell::RefCell::default();
}

/// Little-endian cursor over a byte slice that reports short reads as corruption.
pub(crate) struct Cursor<'a> {
    pub buf: &'a [u8],
    pub pos: usize,
}

impl<'a> Cursor<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.buf.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    pub fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|b| b[0])
    }
    pub fn u16(&mut self) -> Option<u16> {
        self.take(2).map(|b| u16::from_le_bytes([b[0], b[1]]))
    }
    pub fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_le_bytes(b.try_into().unwrap_or_default()))
    }
    pub fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()))
    }
    /// An MCAP string: u32 length then UTF-8 bytes.
    pub fn string(&mut self) -> Option<&'a str> {
        let n = self.u32()? as usize;
        std::str::from_utf8(self.take(n)?).ok()
    }
}

/// Parses the fixed part of a chunk record body (everything before the compressed records).
/// Returns the header fields and the offset of the records within the body.
pub(crate) struct ChunkHead<'a> {
    pub first: u64,
    pub last: u64,
    pub uncompressed: u64,
    pub crc: u32,
    pub compression: &'a str,
    pub compressed: u64,
    pub records_at: usize,
}

pub(crate) fn parse_chunk_head(body: &[u8]) -> Option<ChunkHead<'_>> {
    let mut c = Cursor::new(body);
    let first = c.u64()?;
    let last = c.u64()?;
    let uncompressed = c.u64()?;
    let crc = c.u32()?;
    let compression = c.string()?;
    let compressed = c.u64()?;
    Some(ChunkHead {
        first,
        last,
        uncompressed,
        crc,
        compression,
        compressed,
        records_at: c.pos,
    })
}

/// One chunk's content, decoded.
#[derive(Default)]
pub(crate) struct DecodedChunk {
    pub header: Option<proto::RunHeader>,
    pub steps: Vec<proto::Step>,
    /// The catalog extended by the schema and channel records of this chunk, if it had any.
    pub catalog: Option<Catalog>,
}

/// Reads and decodes one chunk: checks lengths and CRC, decompresses, decodes the messages of
/// known channels whose log_time lies in `[start, end)` (`span`), of each step the `parts`.
/// Channel records found inside the chunk extend a local copy of `catalog`, returned in
/// [`DecodedChunk::catalog`].
pub(crate) fn decode_chunk(
    file: &File,
    path: &Path,
    loc: &ChunkLoc,
    catalog: &Catalog,
    span: (u64, u64),
    parts: StepParts,
) -> Result<DecodedChunk> {
    let corrupt = |what: String| FormatError::Corrupt {
        path: path.to_owned(),
        offset: loc.offset,
        what,
    };
    BUFFERS.with_borrow_mut(|bufs| {
        let ChunkBuffers {
            record,
            records: plain,
            zstd,
        } = bufs;
        read_into(file, path, loc.offset, loc.record_len, record)?;
        if record.first() != Some(&op::CHUNK) {
            return Err(corrupt(
                "chunk index points at a record that is not a chunk".into(),
            ));
        }
        let body = &record[RECORD_PREFIX as usize..];
        let head =
            parse_chunk_head(body).ok_or_else(|| corrupt("chunk header cut short".into()))?;
        let data = body
            .get(head.records_at..)
            .and_then(|d| d.get(..usize::try_from(head.compressed).ok()?))
            .ok_or_else(|| {
                corrupt(format!(
                    "chunk declares {} compressed bytes beyond its record",
                    head.compressed
                ))
            })?;
        if head.uncompressed > MAX_CHUNK_UNCOMPRESSED {
            return Err(corrupt(format!(
                "chunk declares {} uncompressed bytes (limit {MAX_CHUNK_UNCOMPRESSED})",
                head.uncompressed
            )));
        }
        let records: &[u8] = match head.compression {
            "" => data,
            "zstd" => {
                let z = match zstd {
                    Some(z) => z,
                    None => zstd.insert(
                        zstd::bulk::Decompressor::new()
                            .map_err(|e| corrupt(format!("zstd initialisation failed: {e}")))?,
                    ),
                };
                plain.clear();
                plain.reserve_exact(head.uncompressed as usize);
                z.decompress_to_buffer(data, plain)
                    .map_err(|e| corrupt(format!("zstd decompression failed: {e}")))?;
                if plain.len() as u64 != head.uncompressed {
                    return Err(corrupt(format!(
                        "chunk decompressed to {} bytes, header says {}",
                        plain.len(),
                        head.uncompressed
                    )));
                }
                plain
            }
            other => {
                return Err(corrupt(format!(
                    "unsupported chunk compression {other:?} (this build reads zstd)"
                )));
            }
        };
        if head.crc != 0 {
            let crc = crc32fast::hash(records);
            if crc != head.crc {
                return Err(corrupt(format!(
                    "chunk CRC mismatch: stored {:#010x}, computed {crc:#010x}",
                    head.crc
                )));
            }
        }
        parse_records(records, catalog, span, parts, &corrupt)
    })
}

/// Decodes the records of a decompressed chunk (see [`decode_chunk`]).
fn parse_records(
    records: &[u8],
    catalog: &Catalog,
    (start, end): (u64, u64),
    parts: StepParts,
    corrupt: &dyn Fn(String) -> FormatError,
) -> Result<DecodedChunk> {
    let mut out = DecodedChunk::default();
    let mut c = Cursor::new(records);
    while c.pos < records.len() {
        let (Some(opcode), Some(len)) = (c.u8(), c.u64()) else {
            return Err(corrupt("record prefix cut short inside chunk".into()));
        };
        let rec = usize::try_from(len)
            .ok()
            .and_then(|n| c.take(n))
            .ok_or_else(|| corrupt(format!("record of {len} bytes overruns its chunk")))?;
        match opcode {
            op::MESSAGE => {
                let mut m = Cursor::new(rec);
                let (Some(channel), Some(_seq), Some(log_time), Some(_publish)) =
                    (m.u16(), m.u32(), m.u64(), m.u64())
                else {
                    return Err(corrupt("message header cut short".into()));
                };
                let kind = out
                    .catalog
                    .as_ref()
                    .unwrap_or(catalog)
                    .channels
                    .get(&channel)
                    .copied();
                let payload = &rec[m.pos..];
                match kind {
                    Some(ChannelKind::Step) if (start..end).contains(&log_time) => {
                        let step = decode_step(payload, parts).map_err(|e| {
                            corrupt(format!("step message (log_time {log_time}): {e}"))
                        })?;
                        out.steps.push(step);
                    }
                    Some(ChannelKind::Run) if out.header.is_none() => {
                        let h = <proto::RunHeader as prost::Message>::decode(payload)
                            .map_err(|e| corrupt(format!("run header message: {e}")))?;
                        out.header = Some(h);
                    }
                    Some(_) => {}
                    None => {
                        return Err(corrupt(format!("message on undeclared channel {channel}")));
                    }
                }
            }
            op::SCHEMA | op::CHANNEL => {
                let cat = out.catalog.get_or_insert_with(|| catalog.clone());
                match parse_record_checked(opcode, rec) {
                    Ok(mcap::records::Record::Schema { header, .. }) => {
                        cat.add_schema(header.id, &header.name, &header.encoding);
                    }
                    Ok(mcap::records::Record::Channel(ch)) => {
                        cat.add_channel(ch.id, &ch.topic, &ch.message_encoding, ch.schema_id);
                    }
                    _ => return Err(corrupt("unreadable schema or channel record".into())),
                }
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Decides what a channel carries from its topic, encoding and schema name.
pub(crate) fn classify(topic: &str, encoding: &str, schema: &str) -> ChannelKind {
    match (topic, encoding, schema) {
        (crate::RUN_TOPIC, "protobuf", crate::RUN_SCHEMA) => ChannelKind::Run,
        (crate::STEP_TOPIC, "protobuf", crate::STEP_SCHEMA) => ChannelKind::Step,
        _ => ChannelKind::Other,
    }
}

/// One field of an MCAP record's layout, for [`lengths_fit`].
#[derive(Clone, Copy)]
enum Field {
    /// A fixed number of bytes.
    Fixed(usize),
    /// A u32 length, then that many bytes (strings, byte arrays).
    Prefixed,
    /// A u64 length, then that many bytes (attachment data).
    Prefixed64,
    /// A u32 byte length, then string → string entries.
    StrMap,
    /// A u32 byte length, then entries of this many bytes each.
    FixedMap(usize),
}

/// Whether every length field of a record body fits inside the body: checked before the body
/// goes to `mcap::parse_record`, which reserves a declared string length before reading it (a
/// damaged length of 2 GB was an allocation of 2 GB; found by `fuzz/` target mcap_reader).
/// Unknown opcodes are left to the parser (it does not allocate for them).
fn lengths_fit(opcode: u8, body: &[u8]) -> bool {
    use Field::{Fixed, FixedMap, Prefixed, Prefixed64, StrMap};
    let layout: &[Field] = match opcode {
        op::HEADER => &[Prefixed, Prefixed],
        op::SCHEMA => &[Fixed(2), Prefixed, Prefixed, Prefixed],
        // Times, uncompressed size and CRC, the compression's name, the records (a chunk in a
        // summary section reached the parser's string allocation; third fuzz finding).
        op::CHUNK => &[Fixed(28), Prefixed, Prefixed64],
        op::CHANNEL => &[Fixed(4), Prefixed, Prefixed, StrMap],
        op::MESSAGE_INDEX => &[Fixed(2), FixedMap(16)],
        op::CHUNK_INDEX => &[Fixed(32), FixedMap(10), Fixed(8), Prefixed, Fixed(16)],
        // The data, then its CRC: a record too short for them made `mcap::parse_record` slice
        // out of bounds (a panic; found by the fuzz target mcap_reader).
        op::ATTACHMENT => &[Fixed(16), Prefixed, Prefixed, Prefixed64, Fixed(4)],
        op::ATTACHMENT_INDEX => &[Fixed(40), Prefixed, Prefixed],
        op::STATISTICS => &[Fixed(42), FixedMap(10)],
        op::METADATA => &[Prefixed, StrMap],
        op::METADATA_INDEX => &[Fixed(16), Prefixed],
        _ => return true,
    };
    let mut c = Cursor::new(body);
    for f in layout {
        let ok = match *f {
            Fixed(n) => c.take(n).is_some(),
            Prefixed => c.u32().and_then(|n| c.take(n as usize)).is_some(),
            Prefixed64 => c
                .u64()
                .and_then(|n| usize::try_from(n).ok())
                .and_then(|n| c.take(n))
                .is_some(),
            StrMap => c.u32().and_then(|n| c.take(n as usize)).is_some_and(|m| {
                let mut e = Cursor::new(m);
                while e.pos < m.len() {
                    for _ in 0..2 {
                        if e.u32().and_then(|n| e.take(n as usize)).is_none() {
                            return false;
                        }
                    }
                }
                true
            }),
            FixedMap(k) => c
                .u32()
                .and_then(|n| c.take(n as usize))
                .is_some_and(|m| m.len() % k == 0),
        };
        if !ok {
            return false;
        }
    }
    true
}

/// `mcap::parse_record` behind [`lengths_fit`]: a damaged length is an error, not an
/// allocation of what it declares.
pub(crate) fn parse_record_checked(
    opcode: u8,
    body: &[u8],
) -> std::result::Result<mcap::records::Record<'_>, String> {
    if !lengths_fit(opcode, body) {
        return Err("a length field runs past the end of the record".into());
    }
    mcap::parse_record(opcode, body).map_err(|e| e.to_string())
}

//! Reading recordings: [`Recording`] opens a file through its MCAP summary when the file was
//! closed cleanly, or by scanning its records when it was not (a killed run), and streams the
//! decoded steps chunk by chunk.

use std::collections::VecDeque;
use std::fs::File;
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};
use rayon::prelude::*;

use crate::chunk::{
    Catalog, ChannelKind, ChunkLoc, Cursor, DecodedChunk, MAX_RECORD, RECORD_PREFIX, decode_chunk,
    parse_chunk_head, parse_record_checked, read_at,
};
use crate::compact::{Encoding, Expander};
use crate::error::{FormatError, Result};
use crate::verify::DamagedChunk;
use crate::{SCHEMA_MAJOR, proto};

const MAGIC: &[u8] = mcap::MAGIC;
/// Footer record (prefix + 20 bytes) followed by the closing magic.
const FOOTER_LEN: u64 = RECORD_PREFIX + 20 + 8;

/// Which parts of each step a reader decodes. A part left out is skipped in the protobuf
/// message without being decoded (and, in a compact recording, without being re-derived), and
/// comes back empty (`None`): a reader that asks for less must not read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepParts {
    /// The per-contact columns (`Step.contacts`); without them a step holds its per-step fields
    /// and its grains only.
    pub contacts: bool,
}

impl StepParts {
    /// Every part of the step.
    pub const ALL: Self = Self { contacts: true };
    /// The per-step fields and the grains (positions and velocities), not the contacts.
    pub const GRAINS: Self = Self { contacts: false };
}

/// A half-open range of step indices `[start, end)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepRange {
    /// First step included.
    pub start: u64,
    /// First step excluded (`u64::MAX` = to the end).
    pub end: u64,
}

impl StepRange {
    /// Every step.
    pub fn all() -> Self {
        Self {
            start: 0,
            end: u64::MAX,
        }
    }
    /// Steps `start..end_exclusive`.
    pub fn new(start: u64, end_exclusive: u64) -> Self {
        Self {
            start,
            end: end_exclusive,
        }
    }
    /// Steps whose time `n·dt` lies in `[t0, t1)`.
    pub fn from_time(t0: f64, t1: f64, dt: f64) -> Self {
        let to_step = |t: f64| {
            if t.is_finite() {
                (t / dt).ceil().max(0.0) as u64
            } else if t > 0.0 {
                u64::MAX
            } else {
                0
            }
        };
        Self {
            start: to_step(t0),
            end: to_step(t1),
        }
    }
}

impl std::fmt::Display for StepRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.end == u64::MAX {
            write!(f, "steps {}..", self.start)
        } else {
            write!(f, "steps {}..{}", self.start, self.end)
        }
    }
}

/// How a recording that was not closed cleanly ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// Bytes of the file that form complete records (the readable prefix).
    pub valid_bytes: u64,
    /// Size of the file.
    pub file_bytes: u64,
    /// What was found at `valid_bytes`.
    pub reason: String,
}

impl std::fmt::Display for Truncation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "recording was not closed cleanly: {}; its first {} of {} bytes (every complete \
             chunk) are readable",
            self.reason, self.valid_bytes, self.file_bytes
        )
    }
}

/// An opened recording: header decoded, chunk table built; steps are decoded on demand.
#[derive(Debug)]
pub struct Recording {
    pub(crate) path: PathBuf,
    pub(crate) file: File,
    pub(crate) file_bytes: u64,
    header: proto::RunHeader,
    catalog: Catalog,
    /// Chunks in file order.
    pub(crate) chunks: Vec<ChunkLoc>,
    truncation: Option<Truncation>,
    /// Step message count from the summary statistics (clean files only).
    step_count: Option<u64>,
    attachments: Vec<String>,
    /// Offset of the DataEnd record (whose CRC covers every byte before it), if found.
    pub(crate) data_end: Option<u64>,
    /// Skip chunks that cannot be read instead of failing ([`Recording::skip_damaged`]).
    skip_damaged: bool,
    /// Chunks skipped so far.
    skipped: std::sync::Mutex<Vec<DamagedChunk>>,
    /// How the steps are stored.
    encoding: Encoding,
}

/// The schema major versions this build reads, as error messages name them.
const SUPPORTED_MAJORS: &str = "1 (full) and 2 (compact)";

impl Recording {
    /// Opens a recording, reading its summary or, if it has none, scanning it.
    pub fn open(path: &Path) -> Result<Self> {
        let io = |source| FormatError::Io {
            path: path.to_owned(),
            source,
        };
        let file = File::open(path).map_err(io)?;
        let file_bytes = file.metadata().map_err(io)?.len();
        if file_bytes == 0 {
            return Err(FormatError::Empty {
                path: path.to_owned(),
            });
        }
        if file_bytes < MAGIC.len() as u64 || read_at(&file, path, 0, MAGIC.len() as u64)? != MAGIC
        {
            return Err(FormatError::NotMcap {
                path: path.to_owned(),
            });
        }
        let mut rec = Recording {
            path: path.to_owned(),
            file,
            file_bytes,
            header: proto::RunHeader::default(),
            catalog: Catalog::default(),
            chunks: Vec::new(),
            truncation: None,
            step_count: None,
            attachments: Vec::new(),
            data_end: None,
            skip_damaged: false,
            skipped: std::sync::Mutex::new(Vec::new()),
            encoding: Encoding::Full,
        };
        if !rec.read_summary()? {
            rec.scan()?;
        }
        rec.load_header()?;
        Ok(rec)
    }

    fn corrupt(&self, offset: u64, what: impl Into<String>) -> FormatError {
        FormatError::Corrupt {
            path: self.path.clone(),
            offset,
            what: what.into(),
        }
    }

    /// Reads footer and summary section. Returns false when the file has no usable summary.
    fn read_summary(&mut self) -> Result<bool> {
        if self.file_bytes < MAGIC.len() as u64 + FOOTER_LEN {
            return Ok(false);
        }
        let tail_at = self.file_bytes - FOOTER_LEN;
        let tail = read_at(&self.file, &self.path, tail_at, FOOTER_LEN)?;
        if &tail[tail.len() - 8..] != MAGIC || tail[0] != op::FOOTER {
            return Ok(false);
        }
        let mut c = Cursor::new(&tail[RECORD_PREFIX as usize..]);
        let (Some(summary_start), Some(_offsets), Some(crc)) = (c.u64(), c.u64(), c.u32()) else {
            return Ok(false);
        };
        if summary_start == 0 || summary_start >= tail_at || summary_start < MAGIC.len() as u64 {
            return Ok(false);
        }
        // The DataEnd record (opcode, length 4, CRC) ends where the summary starts.
        if let Some(at) = summary_start.checked_sub(RECORD_PREFIX + 4)
            && read_at(&self.file, &self.path, at, 1)?.first() == Some(&op::DATA_END)
        {
            self.data_end = Some(at);
        }
        let summary = read_at(
            &self.file,
            &self.path,
            summary_start,
            tail_at - summary_start,
        )?;
        if crc != 0 {
            // The summary CRC covers the summary section and the footer up to its CRC field.
            let mut h = crc32fast::Hasher::new();
            h.update(&summary);
            h.update(&tail[..RECORD_PREFIX as usize + 16]);
            if h.finalize() != crc {
                return Err(self.corrupt(summary_start, "summary section CRC mismatch"));
            }
        }
        let mut c = Cursor::new(&summary);
        while c.pos < summary.len() {
            let at = summary_start + c.pos as u64;
            let (Some(opcode), Some(len)) = (c.u8(), c.u64()) else {
                return Err(self.corrupt(at, "summary record prefix cut short"));
            };
            let Some(body) = usize::try_from(len).ok().and_then(|n| c.take(n)) else {
                return Err(self.corrupt(
                    at,
                    format!("summary record of {len} bytes overruns the summary"),
                ));
            };
            let record = parse_record_checked(opcode, body)
                .map_err(|e| self.corrupt(at, format!("summary record: {e}")))?;
            match record {
                Record::Schema { header, .. } => {
                    self.catalog
                        .add_schema(header.id, &header.name, &header.encoding);
                }
                Record::Channel(ch) => {
                    self.catalog
                        .add_channel(ch.id, &ch.topic, &ch.message_encoding, ch.schema_id);
                }
                Record::ChunkIndex(ix) => {
                    let end = ix.chunk_start_offset.checked_add(ix.chunk_length);
                    if end.is_none_or(|e| e > summary_start) || ix.chunk_length < RECORD_PREFIX {
                        return Err(self.corrupt(at, format!(
                            "chunk index points outside the data section (offset {}, length {})",
                            ix.chunk_start_offset, ix.chunk_length
                        )));
                    }
                    self.chunks.push(ChunkLoc {
                        offset: ix.chunk_start_offset,
                        record_len: ix.chunk_length,
                        first: ix.message_start_time,
                        last: ix.message_end_time,
                        compressed: ix.compressed_size,
                        uncompressed: ix.uncompressed_size,
                    });
                }
                Record::Statistics(st) => {
                    let steps: u64 = st
                        .channel_message_counts
                        .iter()
                        .filter(|(id, _)| self.catalog.channels.get(id) == Some(&ChannelKind::Step))
                        .map(|(_, n)| *n)
                        .sum();
                    self.step_count = Some(steps);
                }
                Record::AttachmentIndex(ix) => self.attachments.push(ix.name),
                _ => {}
            }
        }
        self.chunks.sort_by_key(|c| c.offset);
        Ok(true)
    }

    /// Walks the records of a file without a usable summary, up to the first incomplete one.
    fn scan(&mut self) -> Result<()> {
        let mut pos = MAGIC.len() as u64;
        let reason = loop {
            if pos == self.file_bytes {
                break "the file ends after a complete record, without footer".to_owned();
            }
            if pos + RECORD_PREFIX > self.file_bytes {
                break format!("a record prefix is cut off at byte {pos}");
            }
            let prefix = read_at(&self.file, &self.path, pos, RECORD_PREFIX)?;
            let opcode = prefix[0];
            let len = u64::from_le_bytes(prefix[1..9].try_into().unwrap_or_default());
            // The MCAP writer starts a chunk with a placeholder length (all ones) and fills it
            // in when the chunk is complete: that placeholder is a writer that stopped
            // half-way through a chunk.
            if opcode == op::CHUNK && len == u64::MAX {
                break format!(
                    "the writer stopped while writing the chunk at byte {pos} (the run was \
                     killed, ran out of disk, or is still running)"
                );
            }
            let Some(end) = pos
                .checked_add(RECORD_PREFIX)
                .and_then(|p| p.checked_add(len))
            else {
                break format!("the record at byte {pos} is damaged (its length field is {len})");
            };
            if end > self.file_bytes {
                let what = if opcode == op::CHUNK {
                    "chunk"
                } else {
                    "record"
                };
                break format!(
                    "the file ends inside the {what} at byte {pos}, {} of its {len} bytes \
                     present (cut short: an interrupted copy, or a full disk)",
                    self.file_bytes - pos - RECORD_PREFIX
                );
            }
            match opcode {
                op::CHUNK => {
                    let head_len = len.min(4096);
                    let head = read_at(&self.file, &self.path, pos + RECORD_PREFIX, head_len)?;
                    let h = parse_chunk_head(&head)
                        .ok_or_else(|| self.corrupt(pos, "chunk header cut short"))?;
                    self.chunks.push(ChunkLoc {
                        offset: pos,
                        record_len: RECORD_PREFIX + len,
                        first: h.first,
                        last: h.last,
                        compressed: h.compressed,
                        uncompressed: h.uncompressed,
                    });
                }
                op::SCHEMA | op::CHANNEL | op::ATTACHMENT if len <= MAX_RECORD => {
                    let body = read_at(&self.file, &self.path, pos + RECORD_PREFIX, len)?;
                    match parse_record_checked(opcode, &body) {
                        Ok(Record::Schema { header, .. }) => {
                            self.catalog
                                .add_schema(header.id, &header.name, &header.encoding);
                        }
                        Ok(Record::Channel(ch)) => {
                            self.catalog.add_channel(
                                ch.id,
                                &ch.topic,
                                &ch.message_encoding,
                                ch.schema_id,
                            );
                        }
                        Ok(Record::Attachment { header, .. }) => self.attachments.push(header.name),
                        Ok(_) => {
                            return Err(self
                                .corrupt(pos, "unreadable schema, channel or attachment record"));
                        }
                        Err(e) => {
                            return Err(self.corrupt(
                                pos,
                                format!("unreadable schema, channel or attachment record: {e}"),
                            ));
                        }
                    }
                }
                op::DATA_END | op::FOOTER => {
                    if opcode == op::DATA_END {
                        self.data_end = Some(pos);
                    }
                    break "the data section ends but the summary or footer is missing or damaged"
                        .to_owned();
                }
                _ => {}
            }
            pos = end;
        };
        self.truncation = Some(Truncation {
            valid_bytes: pos,
            file_bytes: self.file_bytes,
            reason,
        });
        Ok(())
    }

    /// Finds the run header (first message of the run topic, in the first chunk) and checks
    /// that this is a grainflow recording of a schema version we read.
    fn load_header(&mut self) -> Result<()> {
        // In a scanned file, schema and channel records live inside the first chunk.
        let mut header = None;
        for i in 0..self.chunks.len().min(2) {
            let loc = self.chunks[i];
            let decoded = decode_chunk(
                &self.file,
                &self.path,
                &loc,
                &self.catalog,
                (0, 1),
                StepParts::ALL,
            )?;
            if let Some(cat) = decoded.catalog {
                self.catalog = cat;
            }
            if decoded.header.is_some() {
                header = decoded.header;
                break;
            }
        }
        self.check_schemas()?;
        let Some(header) = header else {
            return Err(FormatError::NotGrainflow {
                path: self.path.clone(),
                what: if self.chunks.is_empty() {
                    "the file holds no complete chunk, so no run header".into()
                } else {
                    format!("no {} message in the first chunk", crate::RUN_TOPIC)
                },
            });
        };
        let Some(encoding) = Encoding::of_schema_major(header.schema_major) else {
            return Err(FormatError::UnsupportedVersion {
                path: self.path.clone(),
                found: format!("{}.{}", header.schema_major, header.schema_minor),
                supported: SUPPORTED_MAJORS,
            });
        };
        self.encoding = encoding;
        self.header = header;
        Ok(())
    }

    fn check_schemas(&self) -> Result<()> {
        for (name, _) in self.catalog.schemas.values() {
            if let Some(rest) = name.strip_prefix("grainflow.v") {
                let major = rest.split('.').next().unwrap_or("");
                if major != SCHEMA_MAJOR.to_string() {
                    return Err(FormatError::UnsupportedVersion {
                        path: self.path.clone(),
                        found: format!("grainflow.v{major}"),
                        supported: SUPPORTED_MAJORS,
                    });
                }
            }
        }
        let has = |k| self.catalog.channels.values().any(|&c| c == k);
        let grainflow_topics = has(ChannelKind::Run) && has(ChannelKind::Step);
        if !self.chunks.is_empty() && !grainflow_topics {
            let found: Vec<String> = self
                .catalog
                .topics
                .iter()
                .map(|(t, s)| format!("{t} ({s})"))
                .collect();
            return Err(FormatError::NotGrainflow {
                path: self.path.clone(),
                what: format!(
                    "expected topics {} ({}) and {} ({}) with protobuf encoding; found {}",
                    crate::RUN_TOPIC,
                    crate::RUN_SCHEMA,
                    crate::STEP_TOPIC,
                    crate::STEP_SCHEMA,
                    if found.is_empty() {
                        "no channels".to_owned()
                    } else {
                        found.join(", ")
                    }
                ),
            });
        }
        Ok(())
    }

    /// The file this recording was opened from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run header.
    pub fn header(&self) -> &proto::RunHeader {
        &self.header
    }

    /// `Some` when the file was not closed cleanly (steps are readable up to the cut).
    pub fn truncation(&self) -> Option<&Truncation> {
        self.truncation.as_ref()
    }

    /// Size of the file in bytes.
    pub fn file_bytes(&self) -> u64 {
        self.file_bytes
    }

    /// Names of the attachments (the scene file, `scene.toml`).
    pub fn attachments(&self) -> &[String] {
        &self.attachments
    }

    /// First and last step index held by complete chunks (`None` if there is no step).
    pub fn step_span(&self) -> Option<(u64, u64)> {
        let first = self.chunks.iter().map(|c| c.first).min()?;
        let last = self.chunks.iter().map(|c| c.last).max()?;
        Some((first, last))
    }

    /// Number of step messages: exact from the summary of a clean file; for a truncated file,
    /// the span of steps in its complete chunks (steps are written consecutively).
    pub fn step_count(&self) -> u64 {
        self.step_count
            .unwrap_or_else(|| self.step_span().map_or(0, |(a, b)| b - a + 1))
    }

    /// Number of complete chunks, and their total compressed and uncompressed bytes.
    pub fn chunk_stats(&self) -> (usize, u64, u64) {
        let c: u64 = self.chunks.iter().map(|c| c.compressed).sum();
        let u: u64 = self.chunks.iter().map(|c| c.uncompressed).sum();
        (self.chunks.len(), c, u)
    }

    /// Topics of the file as (topic, schema name), in declaration order.
    pub fn topics(&self) -> &[(String, String)] {
        &self.catalog.topics
    }

    fn chunks_in(&self, range: StepRange) -> Vec<ChunkLoc> {
        self.chunks
            .iter()
            .filter(|c| c.last >= range.start && c.first < range.end)
            .copied()
            .collect()
    }

    /// Decodes the steps of `range` in one chunk; a compact chunk is decoded from its key
    /// frame and its derived columns restored ([`crate::compact`]).
    pub(crate) fn decode(&self, loc: &ChunkLoc, range: StepRange) -> Result<DecodedChunk> {
        self.decode_parts(loc, range, StepParts::ALL)
    }

    /// [`decode`](Self::decode) of the `parts` of each step only.
    fn decode_parts(
        &self,
        loc: &ChunkLoc,
        range: StepRange,
        parts: StepParts,
    ) -> Result<DecodedChunk> {
        let compact = self.encoding == Encoding::Compact;
        let start = if compact { 0 } else { range.start };
        let mut decoded = decode_chunk(
            &self.file,
            &self.path,
            loc,
            &self.catalog,
            (start, range.end),
            parts,
        )?;
        if compact {
            let no_scene = proto::ResolvedScene::default();
            let mut expander = Expander::new(self.header.scene.as_ref().unwrap_or(&no_scene));
            for s in &mut decoded.steps {
                expander
                    .expand(s)
                    .map_err(|what| self.corrupt(loc.offset, what))?;
            }
            decoded.steps.retain(|s| s.step >= range.start);
        }
        Ok(decoded)
    }

    /// How the file stores its steps (from the header's schema major version).
    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// Streams the steps of `range` in order, one chunk in memory at a time.
    pub fn steps(&self, range: StepRange) -> impl Iterator<Item = Result<proto::Step>> + '_ {
        self.step_batches(range, 1).flat_map(|batch| match batch {
            Ok(steps) => steps.into_iter().map(Ok).collect::<Vec<_>>(),
            Err(e) => vec![Err(e)],
        })
    }

    /// Streams the steps of `range` in batches of one chunk each, in order, decoding up to
    /// `window` chunks at a time in parallel on the rayon pool. Memory stays bounded by about
    /// `window` decoded chunks, whatever the size of the file.
    pub fn step_batches(&self, range: StepRange, window: usize) -> StepBatches<'_> {
        self.step_batches_of(range, window, StepParts::ALL)
    }

    /// [`step_batches`](Self::step_batches) decoding only the `parts` of each step: a pass
    /// that reads no contact (the temperature alone) skips their bytes instead of decoding and,
    /// in a compact recording, re-deriving them.
    pub fn step_batches_of(
        &self,
        range: StepRange,
        window: usize,
        parts: StepParts,
    ) -> StepBatches<'_> {
        StepBatches {
            rec: self,
            range,
            parts,
            chunks: self.chunks_in(range).into(),
            window: window.max(1),
            ready: VecDeque::new(),
        }
    }

    /// Like [`steps`](Self::steps) but an error if the range holds no step.
    pub fn steps_nonempty(
        &self,
        range: StepRange,
    ) -> Result<impl Iterator<Item = Result<proto::Step>> + '_> {
        if self.chunks_in(range).is_empty() {
            return Err(self.empty_range(range));
        }
        Ok(self.steps(range))
    }

    fn empty_range(&self, range: StepRange) -> FormatError {
        FormatError::EmptyRange {
            path: self.path.clone(),
            range: range.to_string(),
            available: self.step_span().map_or_else(
                || "no steps".to_owned(),
                |(a, b)| format!("steps {a}..={b}"),
            ),
        }
    }

    /// Decodes one step.
    pub fn read_step(&self, step: u64) -> Result<proto::Step> {
        let range = StepRange::new(step, step.saturating_add(1));
        self.steps(range)
            .next()
            .unwrap_or_else(|| Err(self.empty_range(range)))
    }

    /// From now on, reading steps skips a chunk that cannot be read (CRC mismatch, failed
    /// decompression, undecodable messages) instead of failing, and keeps it in
    /// [`skipped`](Self::skipped) so that the caller can say which steps were lost. Off by
    /// default: data is never dropped silently.
    pub fn skip_damaged(&mut self, on: bool) {
        self.skip_damaged = on;
    }

    /// The chunks skipped so far (see [`skip_damaged`](Self::skip_damaged)), in the order met.
    pub fn skipped(&self) -> Vec<DamagedChunk> {
        self.skipped
            .lock()
            .map(|v| v.clone())
            .unwrap_or_else(|p| p.into_inner().clone())
    }

    fn note_skipped(&self, d: DamagedChunk) {
        match self.skipped.lock() {
            Ok(mut v) => v.push(d),
            Err(p) => p.into_inner().push(d),
        }
    }

    /// The last complete step of the file (`None` if it holds no step).
    pub fn last_step(&self) -> Result<Option<proto::Step>> {
        for loc in self.chunks.iter().rev() {
            let mut decoded = self.decode(loc, StepRange::all())?;
            if let Some(s) = decoded.steps.pop() {
                return Ok(Some(s));
            }
        }
        Ok(None)
    }
}

/// Iterator over the steps of a range, one `Vec` per chunk; see [`Recording::step_batches`].
pub struct StepBatches<'a> {
    rec: &'a Recording,
    range: StepRange,
    parts: StepParts,
    chunks: VecDeque<ChunkLoc>,
    window: usize,
    ready: VecDeque<(ChunkLoc, Result<Vec<proto::Step>>)>,
}

impl Iterator for StepBatches<'_> {
    type Item = Result<Vec<proto::Step>>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some((loc, batch)) = self.ready.pop_front() {
                match batch {
                    Err(e) if self.rec.skip_damaged && DamagedChunk::is_damage(&e) => {
                        self.rec.note_skipped(DamagedChunk::new(&loc, &e));
                        continue;
                    }
                    Err(e) => {
                        self.chunks.clear();
                        return Some(Err(e));
                    }
                    Ok(steps) if steps.is_empty() => continue,
                    Ok(steps) => return Some(Ok(steps)),
                }
            }
            if self.chunks.is_empty() {
                return None;
            }
            let take: Vec<ChunkLoc> = self
                .chunks
                .drain(..self.window.min(self.chunks.len()))
                .collect();
            let (rec, range, parts) = (self.rec, self.range, self.parts);
            let decode =
                |loc: &ChunkLoc| (*loc, rec.decode_parts(loc, range, parts).map(|d| d.steps));
            let batches: Vec<_> = if take.len() == 1 {
                take.iter().map(decode).collect()
            } else {
                take.par_iter().map(decode).collect()
            };
            self.ready.extend(batches);
        }
    }
}

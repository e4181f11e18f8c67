//! Writing recordings: [`RecordingWriter`] appends one `grainflow.v1.Step` message per step to
//! an MCAP file, finishing zstd chunks often enough that a killed run loses little.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use mcap::records::MessageHeader;
use prost::Message as _;

use crate::compact::{CompactStats, Compactor, Encoding};
use crate::error::{FormatError, Result};
use crate::partial::PartialFile;
use crate::view::StepView;
use crate::{
    FILE_DESCRIPTOR_SET, PROFILE, RUN_SCHEMA, RUN_TOPIC, SCENE_ATTACHMENT, STEP_SCHEMA, STEP_TOPIC,
    proto, software_version,
};

/// How a recording is chunked and compressed.
///
/// Defaults were chosen by the measurement in `docs/performance.md` ("Recording format").
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    /// Target uncompressed size of one chunk in bytes; a chunk is finished (and handed to the
    /// operating system) after the step that makes it exceed this. `None`: the encoding's
    /// default, [`default_chunk_size`] (a compact chunk opens with a key frame, so its chunks
    /// are larger).
    pub chunk_size: Option<u64>,
    /// zstd compression level (1 = fastest … 19 = smallest); 0 stores chunks uncompressed.
    pub compression_level: i32,
    /// zstd worker threads: 0 compresses on the calling thread, ≥ 1 in the background. The
    /// bytes written are identical for every value ≥ 1, so recordings stay deterministic.
    pub compression_threads: u32,
    /// Finish the current chunk after at most this many steps (crash-safety bound in steps).
    pub flush_every_steps: u64,
    /// Compact recordings: also finish the chunk after this many steps, so that the next one
    /// opens with a key frame. Fewer steps per chunk cost a key frame's bytes more often (100
    /// steps cost 3.4 % more bytes than 1000 at N = 1000, ν = 0.8); more bound the crash loss
    /// less tightly and can slow re-analysis, since a chunk's steps are derived one after the
    /// other and chunks decode in parallel (`docs/format.md`, "Compact recordings": 1000 was
    /// up to 1.34× slower than 100, within the machine's noise in another run).
    pub key_frame_interval: u64,
    /// Also finish the current chunk when this much wall time passed since the last one
    /// (crash-safety bound in time). Off by default: it makes chunk boundaries, and so the file's
    /// bytes, depend on the machine's speed (the decoded content stays identical).
    pub flush_interval: Option<Duration>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: None,
            compression_level: 1,
            compression_threads: 1,
            flush_every_steps: 1000,
            key_frame_interval: 100,
            flush_interval: None,
        }
    }
}

/// The default chunk size (uncompressed bytes) of each encoding. Full: 4 MiB, a fraction of a
/// second of simulation at any N (`docs/format.md`, "Chunks"). Compact: 32 MiB, because each
/// chunk opens with a key frame that stores every column (about 3.4 compact steps' bytes at
/// N = 16 000, ν = 0.8): with 4 MiB a chunk held 12 steps there and the file was 2.8× smaller
/// than full, with 32 MiB 75 steps and 3.4× (`docs/bench/format.md`, "Key-frame interval").
/// Below ≈ 1 300 grains the 1000-step bound closes compact chunks first.
pub const fn default_chunk_size(encoding: Encoding) -> u64 {
    match encoding {
        Encoding::Full => 4 << 20,
        Encoding::Compact => 32 << 20,
    }
}

/// When a recording written to a file appears under its final name (until then it is written
/// under its temporary name, [`crate::partial_path`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Publish {
    /// At the first flush that holds a step (the first complete chunk), after which the file
    /// grows under its final name: a fresh run. A run that fails or is killed before its first
    /// chunk leaves an existing file at the destination untouched.
    FirstChunk,
    /// Only at [`RecordingWriter::finish`] — unless moved earlier through
    /// [`RecordingWriter::publish_gate`]: a file that replaces one holding more than its first
    /// chunk would (a resumed run copies the old steps, then continues).
    AtFinish,
}

/// Moves the publication of a file recording written with [`Publish::AtFinish`]: a resumed run
/// that has copied the old file's `n` steps calls [`after_steps`](Self::after_steps)`(n + 1)`,
/// so that the file is published at the first flush holding a new step — a superset of the old
/// file — and a resume killed later keeps its progress.
#[derive(Clone, Debug)]
pub struct PublishGate(Arc<AtomicU64>);

impl PublishGate {
    /// Publish at the first flush once at least `steps` steps are written.
    pub fn after_steps(&self, steps: u64) {
        self.0.store(steps.max(1), Ordering::Release);
    }
}

/// Steps and bytes a file writer has handed to the operating system, updated at every flush
/// (shared with progress displays, which project the final size from it).
#[derive(Debug, Default)]
pub struct Flushed {
    steps: AtomicU64,
    bytes: AtomicU64,
    published: AtomicBool,
    /// The longest wall time between two flushes, in nanoseconds.
    longest_gap_ns: AtomicU64,
}

impl Flushed {
    /// (steps, bytes) in the file after the last flush.
    pub fn get(&self) -> (u64, u64) {
        (
            self.steps.load(Ordering::Relaxed),
            self.bytes.load(Ordering::Relaxed),
        )
    }

    /// Whether the file is under its final name yet.
    pub fn published(&self) -> bool {
        self.published.load(Ordering::Acquire)
    }

    /// The longest wall time so far between two flushes (from the writer's creation for the
    /// first): what a kill at the worst moment loses of the run's work.
    pub fn longest_gap(&self) -> Duration {
        Duration::from_nanos(self.longest_gap_ns.load(Ordering::Relaxed))
    }
}

/// Writes a grainflow recording: the run header first, then one message per step.
///
/// A file recording ([`create`](Self::create)) is written under a temporary name and
/// published by [`Publish`]. Dropping the writer without [`finish`](Self::finish) or
/// [`finish_failed`](Self::finish_failed) still closes the MCAP file (the MCAP library writes
/// the summary on drop) and removes a still unpublished file, but errors are then lost.
pub struct RecordingWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    path: PathBuf,
    step_channel: u16,
    sequence: u32,
    buf: Vec<u8>,
    opts: WriterOptions,
    steps_since_flush: u64,
    /// The chunk size in force (the options' or the encoding's default).
    chunk_size: u64,
    /// Uncompressed bytes of the open chunk's records, compared with `chunk_size`.
    chunk_bytes: u64,
    last_flush: Instant,
    file: Option<FileState>,
    /// Compact recordings (schema 2): what each step leaves out.
    compactor: Option<Compactor>,
}

/// Bytes of an MCAP message record besides its data: opcode (1), record length (8), channel id
/// (2), sequence (4), log time (8), publish time (8).
const MESSAGE_RECORD_OVERHEAD: u64 = 31;

/// The file side of a recording written to a path.
struct FileState {
    partial: PartialFile,
    /// Publish at the first flush once this many steps are written (u64::MAX: at finish).
    publish_at: Arc<AtomicU64>,
    /// The destination existed when the recording was created.
    replaces: bool,
    flushed: Arc<Flushed>,
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates a recording at `path` and writes the header: written under its temporary name,
    /// published after its first complete chunk ([`Publish::FirstChunk`]).
    pub fn create(path: &Path, header: &proto::RunHeader, opts: WriterOptions) -> Result<Self> {
        Self::create_with(path, header, opts, Publish::FirstChunk)
    }

    /// [`create`](Self::create) with the moment of publication chosen.
    pub fn create_with(
        path: &Path,
        header: &proto::RunHeader,
        opts: WriterOptions,
        publish: Publish,
    ) -> Result<Self> {
        let partial = PartialFile::new(path);
        let file = partial.create().map_err(|source| FormatError::Io {
            path: partial.path().to_owned(),
            source,
        })?;
        let mut w = Self::with_path(BufWriter::with_capacity(1 << 20, file), path, header, opts)?;
        w.file = Some(FileState {
            replaces: path.exists(),
            partial,
            publish_at: Arc::new(AtomicU64::new(match publish {
                Publish::FirstChunk => 1,
                Publish::AtFinish => u64::MAX,
            })),
            flushed: Arc::default(),
        });
        Ok(w)
    }

    /// Steps and bytes handed to the operating system so far (updated at every flush).
    pub fn flushed(&self) -> Option<Arc<Flushed>> {
        self.file.as_ref().map(|f| Arc::clone(&f.flushed))
    }

    /// The handle that moves this file's publication ([`PublishGate`]).
    pub fn publish_gate(&self) -> Option<PublishGate> {
        self.file
            .as_ref()
            .map(|f| PublishGate(Arc::clone(&f.publish_at)))
    }
}

impl<W: Write + Seek> RecordingWriter<W> {
    /// Starts a recording on any seekable sink (a file, or a `Cursor<Vec<u8>>` in tests).
    pub fn new(w: W, header: &proto::RunHeader, opts: WriterOptions) -> Result<Self> {
        Self::with_path(w, Path::new("<memory>"), header, opts)
    }

    fn with_path(
        w: W,
        path: &Path,
        header: &proto::RunHeader,
        opts: WriterOptions,
    ) -> Result<Self> {
        let path = path.to_owned();
        let mcap_err = |source| FormatError::Mcap {
            path: path.clone(),
            source,
        };
        let compression = (opts.compression_level > 0).then_some(mcap::Compression::Zstd);
        let mut inner = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(software_version())
            .compression(compression)
            .compression_level(u32::try_from(opts.compression_level.max(0)).unwrap_or(0))
            .compression_threads(opts.compression_threads)
            // Chunks are closed by this writer (`write_encoded_step`), never by the MCAP
            // library: its size-closed chunks bypassed `flush`, so their tail waited in the
            // write buffer until the next chunk closed (unreadable after a kill).
            .chunk_size(None)
            .create(w)
            .map_err(mcap_err)?;
        let run_schema = inner
            .add_schema(RUN_SCHEMA, "protobuf", FILE_DESCRIPTOR_SET)
            .map_err(mcap_err)?;
        let step_schema = inner
            .add_schema(STEP_SCHEMA, "protobuf", FILE_DESCRIPTOR_SET)
            .map_err(mcap_err)?;
        let no_meta = BTreeMap::new();
        let run_channel = inner
            .add_channel(run_schema, RUN_TOPIC, "protobuf", &no_meta)
            .map_err(mcap_err)?;
        let step_channel = inner
            .add_channel(step_schema, STEP_TOPIC, "protobuf", &no_meta)
            .map_err(mcap_err)?;
        let data = header.encode_to_vec();
        let msg = MessageHeader {
            channel_id: run_channel,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        inner
            .write_to_known_channel(&msg, &data)
            .map_err(mcap_err)?;
        inner
            .attach(&mcap::Attachment {
                log_time: 0,
                create_time: 0,
                name: SCENE_ATTACHMENT.into(),
                media_type: "application/toml".into(),
                data: header.scene_toml.as_bytes().into(),
            })
            .map_err(mcap_err)?;
        // Files of another major version are only written by tests of the readers: as full.
        let encoding = Encoding::of_schema_major(header.schema_major).unwrap_or(Encoding::Full);
        let compactor = match encoding {
            Encoding::Full => None,
            Encoding::Compact => Some(Compactor::new(header.scene.as_ref().ok_or_else(|| {
                FormatError::InvalidStep {
                    step: 0,
                    what: "a compact recording needs the header's resolved scene".into(),
                }
            })?)),
        };
        Ok(Self {
            chunk_size: opts.chunk_size.unwrap_or(default_chunk_size(encoding)),
            inner,
            path,
            step_channel,
            sequence: 0,
            buf: Vec::new(),
            opts,
            steps_since_flush: 0,
            chunk_bytes: 0,
            last_flush: Instant::now(),
            file: None,
            compactor,
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> FormatError {
        FormatError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Appends one step. The message's log_time is the step index. A compact recording
    /// leaves out what follows from the previous step of the same chunk ([`crate::compact`]).
    pub fn write_step(&mut self, step: &StepView<'_>) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let encoded = match self.compactor.as_mut() {
            Some(c) => c.encode(step, &mut buf),
            None => step.encode(&mut buf),
        };
        let r = encoded.and_then(|()| self.write_message(step.step, &buf));
        self.buf = buf;
        r
    }

    /// Appends one step already encoded as a `grainflow.v1.Step` message (`StepView::encode`),
    /// with step index `step` as its log_time: lets a caller encode on one thread and write on
    /// another, with the same bytes in the file as [`write_step`](Self::write_step). Full
    /// recordings only: a compact step depends on the chunk it lands in, which only the writer
    /// knows.
    pub fn write_encoded_step(&mut self, step: u64, message: &[u8]) -> Result<()> {
        if self.compactor.is_some() {
            return Err(FormatError::InvalidStep {
                step,
                what: "a compact recording encodes its own steps (use write_step)".into(),
            });
        }
        self.write_message(step, message)
    }

    /// What a compact recording left out and stored so far (`None` for a full recording).
    pub fn compact_stats(&self) -> Option<CompactStats> {
        self.compactor.as_ref().map(Compactor::stats)
    }

    fn write_message(&mut self, step: u64, message: &[u8]) -> Result<()> {
        let header = MessageHeader {
            channel_id: self.step_channel,
            sequence: self.sequence,
            log_time: step,
            publish_time: step,
        };
        self.inner
            .write_to_known_channel(&header, message)
            .map_err(|e| self.mcap_err(e))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.steps_since_flush += 1;
        self.chunk_bytes += message.len() as u64 + MESSAGE_RECORD_OVERHEAD;
        let due_by_time = self
            .opts
            .flush_interval
            .is_some_and(|t| self.last_flush.elapsed() >= t);
        let steps_bound = match self.compactor {
            Some(_) => self
                .opts
                .flush_every_steps
                .min(self.opts.key_frame_interval),
            None => self.opts.flush_every_steps,
        };
        if self.steps_since_flush >= steps_bound.max(1)
            || self.chunk_bytes > self.chunk_size
            || due_by_time
        {
            self.flush()?;
        }
        Ok(())
    }

    /// The file (or the name given for a non-file sink) being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends an owned step message (used when copying recordings).
    pub fn write_step_message(&mut self, step: &proto::Step) -> Result<()> {
        self.write_step(&StepView::of(step))
    }

    /// Finishes the current chunk and hands it to the operating system, so that a reader can
    /// see every step written so far even if this process is killed next.
    /// A file recording is published at its first flush that holds a step
    /// ([`Publish::FirstChunk`]).
    pub fn flush(&mut self) -> Result<()> {
        self.inner.flush().map_err(|e| self.mcap_err(e))?;
        if let Some(c) = self.compactor.as_mut() {
            c.chunk_boundary();
        }
        self.steps_since_flush = 0;
        self.chunk_bytes = 0;
        let gap = self.last_flush.elapsed();
        self.last_flush = Instant::now();
        if let Some(f) = self.file.as_mut() {
            f.flushed.longest_gap_ns.fetch_max(
                u64::try_from(gap.as_nanos()).unwrap_or(u64::MAX),
                Ordering::Relaxed,
            );
            f.after_flush(self.sequence, false)?;
        }
        Ok(())
    }

    /// Writes the summary (indexes, statistics, CRCs), flushes the sink and hands back what
    /// is left of the writer.
    fn close(self) -> Result<(W, Option<FileState>)> {
        let RecordingWriter {
            mut inner,
            path,
            file,
            ..
        } = self;
        inner.finish().map_err(|source| FormatError::Mcap {
            path: path.clone(),
            source,
        })?;
        let mut w = inner.into_inner();
        w.flush()
            .map_err(|source| FormatError::Io { path, source })?;
        Ok((w, file))
    }

    /// Writes the summary (indexes, statistics, CRCs) and returns the sink, flushed; a file
    /// recording is published (renamed onto its destination) if it was not yet.
    pub fn finish(self) -> Result<W> {
        let sequence = self.sequence;
        let (w, file) = self.close()?;
        if let Some(mut f) = file {
            f.after_flush(sequence, true)?;
        }
        Ok(w)
    }

    /// Closes the recording of a run that failed. The file is published as `finish` would,
    /// except when it is still unpublished and would replace an existing file: then it is
    /// removed and the existing file is left as it was, so that a run failing before its first
    /// chunk never destroys an earlier recording. Returns whether the steps written are at the
    /// destination (always true for a sink that is not a file).
    pub fn finish_failed(self) -> Result<bool> {
        let sequence = self.sequence;
        let (_, file) = self.close()?;
        match file {
            None => Ok(true),
            Some(f) if f.replaces && !f.partial.is_published() => {
                f.partial.discard();
                Ok(false)
            }
            Some(mut f) => {
                f.after_flush(sequence, true)?;
                Ok(true)
            }
        }
    }
}

impl FileState {
    /// After the bytes written so far reached the operating system (`sequence` steps): records
    /// them and, if due, publishes the file.
    fn after_flush(&mut self, sequence: u32, finishing: bool) -> Result<()> {
        let at = if self.partial.is_published() {
            self.partial.dest()
        } else {
            self.partial.path()
        };
        if let Ok(m) = std::fs::metadata(at) {
            self.flushed.bytes.store(m.len(), Ordering::Relaxed);
        }
        self.flushed
            .steps
            .store(u64::from(sequence), Ordering::Relaxed);
        let due = finishing || u64::from(sequence) >= self.publish_at.load(Ordering::Acquire);
        if due && !self.partial.is_published() {
            let dest = self.partial.dest().to_owned();
            self.partial
                .publish_now()
                .map_err(|source| FormatError::Io { path: dest, source })?;
            self.flushed.published.store(true, Ordering::Release);
        }
        Ok(())
    }
}

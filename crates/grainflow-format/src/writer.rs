//! Writing recordings: [`RecordingWriter`] appends one `grainflow.v1.Step` message per step to
//! an MCAP file, finishing zstd chunks often enough that a killed run loses little.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::records::MessageHeader;
use prost::Message as _;

use crate::error::{FormatError, Result};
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
    /// Target uncompressed size of one chunk in bytes; a chunk is finished once it exceeds it.
    pub chunk_size: u64,
    /// zstd compression level (1 = fastest … 19 = smallest); 0 stores chunks uncompressed.
    pub compression_level: i32,
    /// zstd worker threads: 0 compresses on the calling thread, ≥ 1 in the background. The
    /// bytes written are identical for every value ≥ 1, so recordings stay deterministic.
    pub compression_threads: u32,
    /// Finish the current chunk after at most this many steps (crash-safety bound in steps).
    pub flush_every_steps: u64,
    /// Also finish the current chunk when this much wall time passed since the last one
    /// (crash-safety bound in time). Off by default: it makes chunk boundaries, and so the file's
    /// bytes, depend on the machine's speed (the decoded content stays identical).
    pub flush_interval: Option<Duration>,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            chunk_size: 4 << 20,
            compression_level: 1,
            compression_threads: 1,
            flush_every_steps: 1000,
            flush_interval: None,
        }
    }
}

/// Writes a grainflow recording: the run header first, then one message per step.
///
/// Dropping the writer without [`finish`](Self::finish) still closes the MCAP file (the MCAP
/// library writes the summary on drop), but errors are then lost: call `finish`.
pub struct RecordingWriter<W: Write + Seek> {
    inner: mcap::Writer<W>,
    path: PathBuf,
    step_channel: u16,
    sequence: u32,
    buf: Vec<u8>,
    opts: WriterOptions,
    steps_since_flush: u64,
    last_flush: Instant,
}

impl RecordingWriter<BufWriter<File>> {
    /// Creates (or truncates) `path` and writes the header.
    pub fn create(path: &Path, header: &proto::RunHeader, opts: WriterOptions) -> Result<Self> {
        let file = File::create(path).map_err(|source| FormatError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::with_path(BufWriter::with_capacity(1 << 20, file), path, header, opts)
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
            .chunk_size(Some(opts.chunk_size.max(1)))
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
        Ok(Self {
            inner,
            path,
            step_channel,
            sequence: 0,
            buf: Vec::new(),
            opts,
            steps_since_flush: 0,
            last_flush: Instant::now(),
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> FormatError {
        FormatError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Appends one step. The message's log_time is the step index.
    pub fn write_step(&mut self, step: &StepView<'_>) -> Result<()> {
        let mut buf = std::mem::take(&mut self.buf);
        buf.clear();
        let r = step
            .encode(&mut buf)
            .and_then(|()| self.write_encoded_step(step.step, &buf));
        self.buf = buf;
        r
    }

    /// Appends one step already encoded as a `grainflow.v1.Step` message (`StepView::encode`),
    /// with step index `step` as its log_time: lets a caller encode on one thread and write on
    /// another, with the same bytes in the file as [`write_step`](Self::write_step).
    pub fn write_encoded_step(&mut self, step: u64, message: &[u8]) -> Result<()> {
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
        let due_by_time = self
            .opts
            .flush_interval
            .is_some_and(|t| self.last_flush.elapsed() >= t);
        if self.steps_since_flush >= self.opts.flush_every_steps.max(1) || due_by_time {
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
    pub fn flush(&mut self) -> Result<()> {
        self.inner.flush().map_err(|e| self.mcap_err(e))?;
        self.steps_since_flush = 0;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Writes the summary (indexes, statistics, CRCs) and returns the sink, flushed.
    pub fn finish(mut self) -> Result<W> {
        self.inner.finish().map_err(|e| self.mcap_err(e))?;
        let mut w = self.inner.into_inner();
        w.flush().map_err(|source| FormatError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(w)
    }
}

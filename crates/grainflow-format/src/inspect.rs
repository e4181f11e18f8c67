//! A summary of a recording, as `grainflow inspect` prints it. Only the summary, the chunk
//! headers and the run header are read: inspecting a large file decodes no step.

use crate::proto;
use crate::reader::{Recording, Truncation};

/// What `grainflow inspect` reports about a recording.
#[derive(Debug, Clone)]
pub struct Inspection {
    /// File size in bytes.
    pub file_bytes: u64,
    /// `None` if the file was closed cleanly (summary and footer present).
    pub truncation: Option<Truncation>,
    /// Software that wrote it.
    pub software: String,
    /// Schema version `major.minor`.
    pub schema: String,
    /// How the steps are stored (from the major version).
    pub encoding: crate::Encoding,
    /// The resolved scene.
    pub scene: proto::ResolvedScene,
    /// Topics as (topic, schema name).
    pub topics: Vec<(String, String)>,
    /// Attachment names.
    pub attachments: Vec<String>,
    /// Number of steps recorded (step 0, the initial state, included).
    pub step_count: u64,
    /// First and last step index.
    pub step_span: Option<(u64, u64)>,
    /// Time of the first and last step (n·dt).
    pub time_span: Option<(f64, f64)>,
    /// Strain of the first and last step (γ̇ n dt).
    pub strain_span: Option<(f64, f64)>,
    /// Complete chunks.
    pub chunks: usize,
    /// Compressed and uncompressed bytes of all chunks.
    pub compressed_bytes: u64,
    /// Uncompressed bytes of all chunks.
    pub uncompressed_bytes: u64,
    /// Whether the run reached its planned length (`total_steps`).
    pub complete: bool,
}

impl Inspection {
    /// Gathers the summary of an opened recording.
    pub fn of(rec: &Recording) -> Self {
        let h = rec.header();
        let scene = h.scene.clone().unwrap_or_default();
        let (chunks, compressed_bytes, uncompressed_bytes) = rec.chunk_stats();
        let span = rec.step_span();
        let time = |n: u64| n as f64 * scene.dt;
        Inspection {
            file_bytes: rec.file_bytes(),
            truncation: rec.truncation().cloned(),
            software: h.software.clone(),
            schema: format!("{}.{}", h.schema_major, h.schema_minor),
            encoding: rec.encoding(),
            topics: rec.topics().to_vec(),
            attachments: rec.attachments().to_vec(),
            step_count: rec.step_count(),
            step_span: span,
            time_span: span.map(|(a, b)| (time(a), time(b))),
            strain_span: span
                .map(|(a, b)| (scene.shear_rate * time(a), scene.shear_rate * time(b))),
            chunks,
            compressed_bytes,
            uncompressed_bytes,
            complete: span.is_some_and(|(_, b)| b >= scene.total_steps),
            scene,
        }
    }

    /// Bytes of the readable part of the file (all of it if it was closed cleanly).
    pub fn readable_bytes(&self) -> u64 {
        self.truncation
            .as_ref()
            .map_or(self.file_bytes, |t| t.valid_bytes)
    }

    /// Readable bytes per readable step: a truncated file's unreadable tail (a chunk the writer
    /// did not finish) is not counted against the steps before it.
    pub fn bytes_per_step(&self) -> f64 {
        self.readable_bytes() as f64 / self.step_count.max(1) as f64
    }

    /// Uncompressed chunk bytes over compressed chunk bytes (1 for uncompressed files).
    pub fn compression_ratio(&self) -> f64 {
        if self.compressed_bytes == 0 {
            1.0
        } else {
            self.uncompressed_bytes as f64 / self.compressed_bytes as f64
        }
    }
}

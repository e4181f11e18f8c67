//! The grainflow recording format: protobuf messages (package `grainflow.v1`, sources in
//! `schemas/grainflow/v1/`) stored in MCAP files.
//!
//! This is the only crate that both sides of grainflow share: the simulator writes recordings
//! through [`RecordingWriter`], the analysis and the replay read them through [`Recording`].
//!
//! # Layout of a recording
//!
//! | topic               | schema                   | log_time   | count            |
//! |---------------------|--------------------------|------------|------------------|
//! | [`RUN_TOPIC`]       | `grainflow.v1.RunHeader` | 0          | 1, first message |
//! | [`STEP_TOPIC`]      | `grainflow.v1.Step`      | step index | 1 per step       |
//!
//! MCAP `log_time` and `publish_time` are the **step index**, not nanoseconds of wall clock:
//! the index selects step ranges exactly and keeps recordings byte-for-byte deterministic.
//! Physical time is `step · dt` (see [`proto::Step::time`]). Both schemas carry the same
//! FileDescriptorSet ([`FILE_DESCRIPTOR_SET`], imports included), so any protobuf-aware MCAP
//! reader can decode the file from the file alone. The scene file is attached as
//! [`SCENE_ATTACHMENT`].
//!
//! By default a recording is **compact** (schema major 2, [`compact`]): between key frames —
//! the first step of every chunk — a step leaves out its positions and its contacts' normal,
//! gap and pre-collision velocity, which the reader derives from the previous step with the
//! simulator's own arithmetic ([`kinematics`]); every step the reader hands out is full, bit
//! for bit the one the simulator wrote. `schema_major = 1` files store every column.
//!
//! Messages are grouped into zstd-compressed chunks ([`WriterOptions`]); a chunk is finished,
//! and handed to the operating system, once it exceeds `chunk_size` bytes or holds
//! `flush_every_steps` steps, so a killed writer loses at most the open chunk, and
//! [`Recording::open`] reads such a truncated file up to its last complete chunk.
//!
//! Every file grainflow writes — recordings, tables, figures, replays — goes through
//! [`partial`]: written under a hidden temporary name next to its destination, renamed onto it
//! once complete (a recording: once its first chunk is complete).

pub mod error;
pub mod inspect;
pub mod kinematics;
pub mod lees_edwards;
pub mod partial;
pub mod reader;
pub mod verify;
pub mod view;
pub mod writer;

mod chunk;
pub mod compact;
mod decode;

/// Generated protobuf types of package `grainflow.v1` (see `schemas/grainflow/v1/*.proto`
/// for the meaning, units and sign convention of every field).
#[allow(missing_docs, clippy::all, clippy::pedantic)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/grainflow.v1.rs"));
}

pub use compact::{CompactStats, Encoding};
pub use error::{FormatError, Result};
pub use inspect::Inspection;
pub use partial::{PartialFile, partial_path, write_atomically};
pub use reader::{Recording, StepParts, StepRange, Truncation};
pub use verify::{DamagedChunk, DataCrc, Verification};
pub use view::{ContactsView, GrainsView, StepView, bitwise_eq};
pub use writer::{Flushed, Publish, PublishGate, RecordingWriter, WriterOptions};

/// Major version of full recordings (every column of every step), and of the protobuf
/// package (`grainflow.v1`) both encodings use.
pub const SCHEMA_MAJOR: u32 = 1;
/// Major version of compact recordings ([`compact`]): the same messages with the columns that
/// follow from the previous step left out between key frames. A reader of major 1 only
/// refuses such files instead of reading empty positions.
pub const SCHEMA_MAJOR_COMPACT: u32 = 2;
/// Highest minor version of major 1 this crate writes (additions only). 1 added `Step.dt`,
/// `ResolvedScene.stepping` and `SolverSettings.activation` ([`SCHEMA_MINOR_ACTIVATION`]);
/// 2 added `SolverSettings.relaxation_rule` ([`SCHEMA_MINOR_RELAXATION`]); 3 added
/// `ResolvedScene.initial_placement`. A writer puts the lowest minor version whose fields the
/// file uses ([`SCHEMA_MINOR_BASE`] for a fixed-step run with overlap activation, a fixed ω and
/// uniform placement), so such files stay byte-identical to 1.0 files.
pub const SCHEMA_MINOR: u32 = 3;
/// The minor version (of major 1) that added adaptive steps and predictive activation.
pub const SCHEMA_MINOR_ACTIVATION: u32 = 1;
/// The minor version (of major 1) that added the adaptive relaxation rule.
pub const SCHEMA_MINOR_RELAXATION: u32 = 2;
/// Highest minor version of major 2 (compact) this crate writes: 1 added
/// `SolverSettings.relaxation_rule` ([`SCHEMA_MINOR_COMPACT_RELAXATION`]), 2
/// `ResolvedScene.initial_placement` (2.0 has every field of 1.1).
pub const SCHEMA_MINOR_COMPACT: u32 = 2;
/// The minor version (of major 2) that added the adaptive relaxation rule.
pub const SCHEMA_MINOR_COMPACT_RELAXATION: u32 = 1;
/// Minor version of a file that uses no field added after 1.0.
pub const SCHEMA_MINOR_BASE: u32 = 0;

/// Topic of the single [`proto::RunHeader`] message.
pub const RUN_TOPIC: &str = "/grainflow/run";
/// Topic of the [`proto::Step`] messages, one per step.
pub const STEP_TOPIC: &str = "/grainflow/step";
/// Fully qualified protobuf name of the header message (the MCAP schema name).
pub const RUN_SCHEMA: &str = "grainflow.v1.RunHeader";
/// Fully qualified protobuf name of the step message (the MCAP schema name).
pub const STEP_SCHEMA: &str = "grainflow.v1.Step";
/// Name of the MCAP attachment that holds the scene file as given.
pub const SCENE_ATTACHMENT: &str = "scene.toml";
/// MCAP profile written in the header record.
pub const PROFILE: &str = "grainflow";

/// Serialized `google.protobuf.FileDescriptorSet` of `schemas/grainflow/v1` (imports included),
/// the schema data of both topics.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/grainflow_v1.fds"));

/// Decodes one `grainflow.v1.Step` message with the bulk column decoder the reader uses (the
/// result equals prost's decoding of the same bytes); the error says why the bytes are not a
/// step. For tools and the fuzz targets (`fuzz/`).
pub fn decode_step_message(message: &[u8]) -> std::result::Result<proto::Step, String> {
    decode::decode_step(message, StepParts::ALL).map_err(|e| e.to_string())
}

/// The software string written into new headers, e.g. `grainflow 0.1.0`.
pub fn software_version() -> String {
    format!("grainflow {}", env!("CARGO_PKG_VERSION"))
}

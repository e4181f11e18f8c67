//! `grainflow export`: the frames of a recording as Parquet files (`steps.parquet`,
//! `grains.parquet`, `contacts.parquet`), written chunk by chunk in bounded memory, for
//! Python polars, DuckDB or pandas.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use grainflow_format::{PartialFile, Recording};
use polars::prelude::*;

use crate::error::{AnalysisError, Result};
use crate::frames::FrameBuilder;
use crate::options::{AnalysisOptions, RunContext};

/// What [`export_parquet`] wrote.
#[derive(Debug, Clone)]
pub struct Exported {
    /// The three files.
    pub files: Vec<PathBuf>,
    /// Steps written.
    pub steps: u64,
    /// Grain rows written.
    pub grain_rows: u64,
    /// Contact rows written.
    pub contact_rows: u64,
    /// Warnings (truncated recording).
    pub warnings: Vec<String>,
}

/// The Parquet key–value metadata of a frame: `grainflow.unit.NAME` and
/// `grainflow.description.NAME` of every column ([`crate::frames::COLUMN_DOCS`]), so that
/// polars and pyarrow users see them with the data.
fn column_metadata(df: &DataFrame) -> KeyValueMetadata {
    let mut kv = Vec::new();
    for name in df.get_column_names() {
        if let Some((unit, description)) = crate::frames::column_doc(name.as_str()) {
            kv.push((format!("grainflow.unit.{name}"), unit.to_owned()));
            kv.push((
                format!("grainflow.description.{name}"),
                description.to_owned(),
            ));
        }
    }
    KeyValueMetadata::from_static(kv)
}

/// One exported table's Parquet writer, over a buffered file (the writer issues a system call
/// per page otherwise; its `finish` flushes the buffer and reports a failed flush).
type TableWriter = polars::io::parquet::write::BatchedWriter<BufWriter<File>>;

/// Writes the `steps`, `grains` and `contacts` frames of the selected steps of `path`
/// (selection and warm-up cut as in the analysis) into `dir`.
pub fn export_parquet(path: &Path, opts: &AnalysisOptions, dir: &Path) -> Result<Exported> {
    let mut rec = Recording::open(path)?;
    rec.skip_damaged(opts.skip_damaged);
    let ctx = RunContext::new(&rec, opts)?;
    std::fs::create_dir_all(dir).map_err(AnalysisError::io(dir))?;
    let names = ["steps", "grains", "contacts"];
    let files: Vec<PathBuf> = names
        .iter()
        .map(|n| dir.join(format!("{n}.parquet")))
        .collect();
    // Each file is written under its temporary name and published once all are complete.
    let mut writers: Vec<Option<(PartialFile, TableWriter)>> = vec![None, None, None];
    let mut builder = FrameBuilder::default();
    let (mut steps, mut grain_rows, mut contact_rows) = (0u64, 0u64, 0u64);
    for batch in rec.step_batches(ctx.range, opts.decode_window()) {
        let b = builder.build(batch?, &ctx)?;
        let frames = [b.steps_frame()?, b.grains_frame()?, b.contacts_frame()?];
        steps += b.len() as u64;
        grain_rows += frames[1].height() as u64;
        contact_rows += frames[2].height() as u64;
        for (k, df) in frames.iter().enumerate() {
            if writers[k].is_none() {
                let partial = PartialFile::new(&files[k]);
                let f = partial
                    .create()
                    .map_err(AnalysisError::io(partial.path()))?;
                let w = ParquetWriter::new(BufWriter::new(f))
                    .with_key_value_metadata(Some(column_metadata(df)))
                    .batched(df.schema().as_ref())
                    .map_err(AnalysisError::polars(format!(
                        "opening {}",
                        files[k].display()
                    )))?;
                writers[k] = Some((partial, w));
            }
            if let Some((_, w)) = writers[k].as_mut() {
                w.write_batch(df).map_err(AnalysisError::polars(format!(
                    "writing {}",
                    files[k].display()
                )))?;
            }
        }
    }
    if steps == 0 {
        return Err(AnalysisError::EmptySelection {
            path: path.to_owned(),
            what: format!("no steps could be read in {}", ctx.range),
        });
    }
    let mut finished = Vec::new();
    for (k, w) in writers.into_iter().enumerate() {
        if let Some((partial, w)) = w {
            w.finish().map_err(AnalysisError::polars(format!(
                "closing {}",
                files[k].display()
            )))?;
            drop(w);
            finished.push((k, partial));
        }
    }
    for (k, partial) in finished {
        partial.publish().map_err(AnalysisError::io(&files[k]))?;
    }
    let mut warnings: Vec<String> = rec
        .truncation()
        .map(|t| {
            vec![format!(
                "truncated recording, exported up to its last complete chunk: {t}"
            )]
        })
        .unwrap_or_default();
    warnings.extend(crate::run::damage_warnings(&rec));
    Ok(Exported {
        files,
        steps,
        grain_rows,
        contact_rows,
        warnings,
    })
}

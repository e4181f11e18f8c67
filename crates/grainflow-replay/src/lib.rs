//! Visual replay of grainflow recordings in the rerun viewer (to be filled by the replay issue).
//!
//! Will turn a recording into a rerun stream: grains as disks coloured by contact network,
//! contacts as force chains, the Lees–Edwards cell, and the stress time series, on step and
//! strain timelines.

//! `archive`: MCAP run archives and recorded demonstrations, as plain data in, bytes out.
//!
//! Two file formats, both standard MCAP that the Python `mcap` reader and Foxglove open
//! (JSON-schema channels with JSON messages, full summary section, uncompressed chunks):
//!
//! * run archives ([`write_run_archive`], [`read_run_archive`], [`inspect`]; into a file
//!   with [`write_run_archive_to`], the attachments' bytes read as it goes): the pipeline
//!   file as run, overrides, lock, environment, run events, metrics, every file input as an
//!   attachment, and every artifact as an attachment (or only its hash);
//! * demonstrations ([`write_demonstrations`], [`read_demonstrations`]): per step the state,
//!   the demonstrator's true action, the perceived effects, the recognised action with its
//!   posterior, and the state transition; plus YAML and CSV forms that users write themselves
//!   ([`parse_demonstrations_yaml`], [`parse_demonstrations_csv`], [`load_demonstrations`]).
//!
//! [`RunArchiveFile`] reads a run archive from its file without holding it (an attachment's
//! bytes are read when asked for).
//!
//! [`restore_layout`] maps an archive's input paths to paths inside one restore directory,
//! for re-executing an archived run elsewhere.
//!
//! Writing is byte-deterministic. Reading goes through a strict scanner ([`scan`]) that
//! checks every record, CRC and index, and reports damage as an [`ArchiveError`] naming the
//! record kind and byte offset; no input makes it panic. `archive/README.md` documents the
//! formats.

mod bag;
mod bag_rows;
mod compare;
mod demo_text;
mod demonstrations;
mod error;
mod format;
pub mod foxglove;
mod inspect;
mod inspect_summary;
mod jsonnum;
mod restore;
pub mod ros2;
mod run_archive;
mod run_archive_file;
pub mod scan;
mod stage_kinds;
mod summary;
mod writer;

pub use bag::{BAG_METADATA, BagFile, BagMessage, BagTopic, read_bag, summarize_bag};
pub use bag_rows::{BagCell, BagColumn, read_bag_rows};
pub use compare::{ArtifactDifference, compare_artifacts};
pub use demo_text::{load_demonstrations, parse_demonstrations_csv, parse_demonstrations_yaml};
pub use demonstrations::{
    DEMO_LOG_TOPIC, DemoStep, Demonstrations, EFFECTS_TOPIC, INFO_METADATA, PerceivedEffects,
    RECOGNITION_TOPIC, Recognition, RecordingView, SCENE_TOPIC, STATE_TOPIC, STRIP_TOPIC, TF_TOPIC,
    TRANSITION_TOPIC, TRUE_ACTION_TOPIC, Transition, read_demonstrations, write_demonstrations,
    write_recording,
};
pub use error::{ArchiveError, RecordKind};
pub use format::{
    DEMONSTRATIONS_FORMAT, FORMAT_METADATA, FORMAT_VERSION, RUN_ARCHIVE_FORMAT, TIMELINE_METADATA,
};
pub use inspect::{ArtifactCheck, InputCheck, InspectReport, RunFileCheck, StageSummary, inspect};
pub use inspect_summary::{Summary, human_bytes, human_ms, stage_state};
pub use restore::{ABSOLUTE_DIR, RestoreLayout, UP_DIR, WORKSPACE_DIR, restore_layout};
pub use run_archive::{
    ARTIFACTS_TOPIC, ArtifactEntry, AttachmentBytes, ENVIRONMENT_METADATA, EVENTS_TOPIC, EventKind,
    HASHES_METADATA, HashCheck, HeldBytes, INPUT_ATTACHMENT_PREFIX, InputFile, LOCK_ATTACHMENT,
    METRICS_TOPIC, Metric, OVERRIDES_METADATA, PIPELINE_ATTACHMENT, RUN_LOG_TOPIC, RunArchive,
    RunEvent, ScanCounts, event_times, read_run_archive, write_run_archive, write_run_archive_to,
};
pub use run_archive_file::RunArchiveFile;
pub use stage_kinds::{COMMAND_KIND, CommandLine, StageKindInfo, stage_kinds};
pub use summary::{
    ChannelSummary, McapKind, McapSummary, MessageDetail, is_bag_metadata, summarize_mcap,
};
pub use writer::{CHUNK_SIZE, LIBRARY};

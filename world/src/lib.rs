//! The world that is not learning: what a mission is, how to judge one, and how its files
//! are read and written. Both the trainer and firmware-sim stand on it.
//!
//! - [`scenario`]: the named layouts and scenario files of docs/spec.md, seeded episode draws.
//! - [`changing`]: threats that change in flight: their scenario-file fields and the
//!   `popup-N` / `mobile-N` families.
//! - [`threat_fields`]: the scenario-file fields of those threats' rules.
//! - [`airframe`]: the `[airframe]` table and `--airframe` names, to a validated
//!   `runtime::Airframe`.
//! - [`bench`]: the fixed benchmark suite of dense belts (`scenarios/bench/`), never trained on.
//! - [`path`]: shortest safe paths around radar discs (FL ratio, solvability, planner).
//! - [`metrics`]: the paper's per-episode statistics and their aggregate summary.
//! - [`files`]: atomic writes and the one read of every input file, size-capped and of
//!   regular files only ([`files::read_capped`]; scenario files with
//!   [`scenario::MAX_SCENARIO_FILE_BYTES`], model blobs with [`files::MAX_BLOB_BYTES`]).
//! - [`lock`]: one writer per directory ([`lock::DirLock`], an `flock` released when its
//!   process ends), for the commands that write a run.
//! - [`stdout`]: the command-line tools' standard output ([`out!`]), which a reader may
//!   close early without a panic.
//! - [`terminal`]: names from files escaped for a terminal, and an error as one short line.
//!
//! It does not learn (no environment, rewards, policies or training: that is `trainer`),
//! does not speak MAVLink (that is `firmware-sim`) and does not run on the MCU (the mission
//! rules, kinematics and threats it uses come from the no_std `runtime`). It depends on
//! `runtime` and ordinary crates only, never on `trainer`, so firmware-sim can be built
//! without the learning stack.

pub mod airframe;
pub mod bench;
pub mod changing;
pub mod files;
pub mod lock;
pub mod metrics;
pub mod path;
pub mod scenario;
pub mod stdout;
pub mod terminal;
pub mod threat_fields;

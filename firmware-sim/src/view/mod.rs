//! The mission view: what an operator sees of a mission in a browser, live or from a
//! `.tlog` (`firmware-sim view`, `run --view`). `record` turns the frames the mission
//! computer saw into the mission as the page draws it (threats with nominal and suppressed
//! radii, tracks, exposure, events, decisions); `geojson` writes that record for GIS tools;
//! `server` serves the page (plain HTML, SVG and script embedded in the binary, nothing
//! fetched from outside) and pushes a live mission's updates as server-sent events.
//! docs/firmware-sim.md has the page's parts and the measurements.

pub mod geojson;
pub mod record;
pub mod server;

pub use geojson::geojson;
pub use record::{Cursor, Decision, Event, MissionRecord, Sample, ThreatView, SAMPLE_US};
pub use server::{serve, Live, ViewError, ViewServer, UPDATE_MS};

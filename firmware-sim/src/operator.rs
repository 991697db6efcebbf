//! What an operator sees, from the command line: `firmware-sim view` (a recorded `.tlog`
//! in the browser, or as GeoJSON) and the `--view` / `--geojson` flags of `run` (the live
//! mission). The mission record, the page and its server are the library's
//! ([`firmware_sim::view`]); this module only builds them from the flags and prints where
//! the page is.

use anyhow::{Context, Result};
use clap::Args;
use firmware_sim::sim::Flight;
use firmware_sim::view::{self, Live, MissionRecord};
use std::path::PathBuf;
use std::sync::Arc;
use world::scenario::Scenario;

/// Where a run's mission is shown (`run`).
#[derive(Args, Clone, Default)]
pub struct ViewFlags {
    /// Serve the live mission view on this address (e.g. `127.0.0.1:8080`; port 0 picks
    /// one, printed on stderr): open it in a browser.
    #[arg(long, value_name = "HOST:PORT")]
    pub view: Option<String>,
    /// Write the mission as GeoJSON (tracks, threats, events, decisions) here at the end.
    #[arg(long, value_name = "FILE")]
    pub geojson: Option<PathBuf>,
}

/// `firmware-sim view`: a recorded mission in the browser.
#[derive(Args)]
pub struct ViewArgs {
    /// The `.tlog` to show (`run --tlog`, `pil --tlog`, `companion --tlog`).
    pub tlog: PathBuf,
    /// The scenario the tlog's mission flew (its threats are not in the tlog).
    #[arg(long, default_value = "paper-3")]
    pub scenario: String,
    /// Its episode seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Its `--autopilot` and `--home` (the home places the map on the earth for GeoJSON and
    /// ArduPlane's repositions).
    #[command(flatten)]
    pub autopilot: crate::AutopilotArgs,
    /// Serve the page on this address (port 0 picks one); the address is printed on stdout.
    #[arg(long, default_value = "127.0.0.1:8080", value_name = "HOST:PORT")]
    pub listen: String,
    /// Write the mission as GeoJSON here and exit instead of serving.
    #[arg(long, value_name = "FILE")]
    pub geojson: Option<PathBuf>,
}

fn write_geojson(path: &std::path::Path, live: &Live) -> Result<()> {
    let text = live.with(|r| view::geojson(r).to_string());
    world::files::write_atomic(path, text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// `firmware-sim view`.
pub fn view(a: ViewArgs) -> Result<()> {
    let scenario = Scenario::resolve(&a.scenario)?;
    let start = scenario.episode(a.seed)?.state;
    let bytes = world::files::read_capped(&a.tlog, 1 << 30)
        .with_context(|| format!("reading {}", a.tlog.display()))?;
    let record = MissionRecord::from_tlog(
        &bytes,
        &scenario.name,
        a.seed,
        &start,
        crate::profile(&a.autopilot)?.home,
    )
    .with_context(|| format!("{}", a.tlog.display()))?;
    let live = Live::new(record, None);
    if let Some(path) = &a.geojson {
        return write_geojson(path, &live);
    }
    let server = view::serve(&a.listen, live)?;
    world::out!("view: http://{}/", server.addr);
    loop {
        std::thread::park();
    }
}

/// The live view of `flight` if `flags` ask for one (or for GeoJSON): the record it fills.
pub fn live(flags: &ViewFlags, flight: &Flight) -> Result<Option<Arc<Live>>> {
    if flags.view.is_none() && flags.geojson.is_none() {
        return Ok(None);
    }
    let start = flight.scenario.episode(flight.seed)?.state;
    let record = MissionRecord::new(
        &flight.scenario.name,
        flight.seed,
        &start,
        flight.profile.home,
    );
    let wall = flight
        .realtime
        .then(|| firmware_sim::sim::unix_now_us() as f64 * 1e-3);
    let live = Live::new(record, wall);
    if let Some(addr) = &flags.view {
        let server = view::serve(addr, live.clone())?;
        eprintln!("view: http://{}/", server.addr);
    }
    Ok(Some(live))
}

/// After the run: its GeoJSON, if asked for.
pub fn finish(flags: &ViewFlags, live: Option<&Live>) -> Result<()> {
    match (&flags.geojson, live) {
        (Some(path), Some(live)) => write_geojson(path, live),
        _ => Ok(()),
    }
}

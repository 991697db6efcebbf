//! The `--airframe` flag of `train`, `eval`, `plot` and `bench`, and the one order in which
//! a mission's airframe is chosen: the command line, then the config file's `[airframe]`
//! table, then the scenario file's `[airframe]` table, then `paper` (docs/spec.md
//! section 2a).
//!
//! It only chooses; the tables are read by `world::airframe` and flown by
//! `runtime::airframe`.
use anyhow::{Context, Result};
use runtime::Airframe;
use serde::Deserialize;
use std::path::Path;
use world::airframe::AirframeTable;
use world::scenario::Scenario;

/// Help text of every `--airframe` flag.
pub const HELP: &str = "How the UAVs fly: `paper` (eq. 1) or `fixed-wing` (a 45-degree bank \
    envelope, docs/spec.md section 2a); overrides the config's and the scenario's [airframe]";

/// The clap value parser of `--airframe`: a known name, kept as written.
pub fn parse_name(s: &str) -> Result<String, String> {
    world::airframe::by_name(s)
        .map(|_| s.to_string())
        .map_err(|e| e.to_string())
}

/// `--airframe`, when given, replaces a training config's `[airframe]` (and is saved with
/// the run's config): `trainer train` and `trainer experiment` alike.
pub fn override_training(config: &mut trainer::learn::Config, flag: Option<&str>) {
    if let Some(name) = flag {
        config.airframe = Some(world::airframe::AirframeTable::named(name));
    }
}

/// The `[airframe]` table of a config file, if the file has one. The file may be a whole
/// training config or a reward-only one (as `eval --config` takes it), so only the table is
/// read here; the file itself is read as every config is, capped and never blocking.
pub fn from_config(path: Option<&Path>) -> Result<Option<Airframe>> {
    let Some(path) = path else {
        return Ok(None);
    };
    let bytes = world::files::read_capped(path, trainer::learn::config::MAX_CONFIG_BYTES)
        .context("reading config")?;
    let text = String::from_utf8(bytes)
        .map_err(|_| anyhow::anyhow!("config {}: not UTF-8 text", path.display()))?;
    let value: toml::Table = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("config {}: {}", path.display(), e.message()))?;
    let Some(table) = value.get("airframe") else {
        return Ok(None);
    };
    let t = AirframeTable::deserialize(table.clone())
        .map_err(|e| anyhow::anyhow!("config {}: [airframe]: {}", path.display(), e.message()))?;
    Ok(Some(
        t.resolve()
            .with_context(|| format!("config {}", path.display()))?,
    ))
}

/// Sets the airframe of `scenarios` by the resolution order: `--airframe`, then the
/// config's table; with neither each scenario keeps its own.
pub fn choose<'a>(
    flag: Option<&str>,
    config: Option<&Path>,
    scenarios: impl IntoIterator<Item = &'a mut Scenario>,
) -> Result<()> {
    let chosen = match flag {
        Some(name) => Some(world::airframe::by_name(name)?),
        None => from_config(config)?,
    };
    Scenario::fly_all_with(scenarios, chosen);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_beats_the_config_which_beats_the_scenario() {
        let dir = std::env::temp_dir().join(format!("airframe-choose-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cfg = dir.join("c.toml");
        std::fs::write(&cfg, "[airframe]\nname = \"fixed-wing\"\n").unwrap();
        let file = |a| Scenario {
            airframe: a,
            ..Scenario::default()
        };
        let mut s = [file(Airframe::Paper)];
        choose(None, None, &mut s).unwrap();
        assert_eq!(s[0].airframe, Airframe::Paper);
        choose(None, Some(&cfg), &mut s).unwrap();
        assert_eq!(s[0].airframe, Airframe::FIXED_WING);
        choose(Some("paper"), Some(&cfg), &mut s).unwrap();
        assert_eq!(s[0].airframe, Airframe::Paper);
        assert!(parse_name("glider").unwrap_err().contains("glider"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

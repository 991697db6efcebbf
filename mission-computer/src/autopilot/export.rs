//! The profiles for tools that are not Rust: [`write_json`] renders every registered
//! profile as the JSON of `tools/autopilots.json`, which `tools/tlog_check.py` reads instead
//! of naming autopilots itself. A test renders it again and compares it byte for byte with
//! the committed file, so the two cannot disagree.
//!
//! What a profile sends is not restated here: it is found by asking the profile, once per
//! tick (its setpoint stream) and for one decision (a sample setpoint, the commands it
//! answers with, as [`crate::command::encode`] puts them on the wire). What it does not do:
//! read or write files (the test does), allocate.

use super::Autopilot;
use crate::command::{encode, Cmd, Wire};
use crate::home::Home;
use crate::protocol::SetpointFields;
use core::fmt::{self, Write};
use mavlink::dialects::common::MavCmd;

/// A decision's setpoint in the middle of the map, flying north at 125 m/s: inside the
/// envelope, so every profile answers it with the commands it sends per decision.
const SAMPLE: SetpointFields = SetpointFields {
    time_boot_ms: 0,
    target_system: 1,
    pos_ned_m: [50_000.0, 50_000.0, -5_000.0],
    vel_ned_mps: [125.0, 0.0, 0.0],
};

/// Writes the registered profiles as JSON, one profile per line: for each its names, the
/// `HEARTBEAT.autopilot` expected back, the flight mode (number and name), the setpoints
/// streamed before the mode request, and the messages sent per tick and per decision
/// (message name, command id and name).
pub fn write_json(out: &mut impl Write) -> fmt::Result {
    writeln!(out, "{{")?;
    writeln!(
        out,
        "  \"about\": \"the mission computer's autopilot profiles, written by mission_computer::autopilot::write_json from mission-computer/src/autopilot/ and checked against it by that crate's tests; do not edit\","
    )?;
    writeln!(out, "  \"default\": {:?},", Autopilot::DEFAULT.name())?;
    writeln!(out, "  \"autopilots\": [")?;
    for (i, &a) in Autopilot::ALL.iter().enumerate() {
        let p = a.profile();
        write!(
            out,
            "    {{\"name\": {:?}, \"names\": [{:?}",
            p.name, p.name
        )?;
        for alias in p.aliases {
            write!(out, ", {alias:?}")?;
        }
        write!(
            out,
            "], \"mav_autopilot\": {}, \"flight_mode\": {}, \"flight_mode_name\": {:?}, \"setpoints_before_mode\": {}, \"per_tick\": [",
            p.mav_autopilot, p.flight_mode, p.flight_mode_name, p.setpoints_before_mode
        )?;
        if p.streams_setpoints {
            write!(
                out,
                "{{\"message\": \"SET_POSITION_TARGET_LOCAL_NED\", \"command\": null, \"name\": \"SET_POSITION_TARGET_LOCAL_NED\"}}"
            )?;
        }
        write!(out, "], \"per_decision\": [")?;
        let home = Home::default();
        let mut commands = heapless::Vec::<Cmd, 4>::new();
        (p.decision_commands)(&SAMPLE, &home, None, &mut |c| {
            let _ = commands.push(c); // one per command slot: four at most
        });
        for (k, c) in commands.iter().enumerate() {
            let (message, id) = match encode(c, SAMPLE.target_system, 0) {
                Wire::Long(d) => ("COMMAND_LONG", d.command),
                Wire::Int(d) => ("COMMAND_INT", d.command),
            };
            let name = command_name(id);
            let sep = if k == 0 { "" } else { ", " };
            write!(
                out,
                "{sep}{{\"message\": \"{message}\", \"command\": {}, \"name\": \"{name}\"}}",
                id as u16
            )?;
        }
        let comma = if i + 1 < Autopilot::ALL.len() {
            ","
        } else {
            ""
        };
        writeln!(out, "]}}{comma}")?;
    }
    writeln!(out, "  ]")?;
    writeln!(out, "}}")
}

/// A command's name without the `MAV_CMD_` prefix (`DO_REPOSITION`), from the dialect's
/// own `Debug` spelling of its id.
fn command_name(id: MavCmd) -> heapless::String<64> {
    let mut full = heapless::String::<64>::new();
    // The longest common-dialect command name has 47 characters: it fits.
    let _ = write!(full, "{id:?}");
    let mut name = heapless::String::new();
    let _ = name.push_str(full.strip_prefix("MAV_CMD_").unwrap_or(&full));
    name
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed export, beside the tool that reads it.
    const FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../tools/autopilots.json");

    #[test]
    fn the_committed_export_is_the_rust_definition_byte_for_byte() {
        let mut want = String::new();
        write_json(&mut want).unwrap();
        let have = std::fs::read_to_string(FILE).unwrap_or_default();
        if have != want && std::env::var_os("MC_WRITE_AUTOPILOTS").is_some() {
            std::fs::write(FILE, &want).unwrap();
            return;
        }
        assert!(
            have == want,
            "tools/autopilots.json is not what mission-computer/src/autopilot/ defines; rewrite it with \
             `MC_WRITE_AUTOPILOTS=1 cargo test -p mission-computer --release --locked export`. Expected:\n{want}"
        );
    }

    #[test]
    fn the_export_names_what_each_profile_sends() {
        let mut s = String::new();
        write_json(&mut s).unwrap();
        let px4 = s.lines().find(|l| l.contains("\"name\": \"px4\"")).unwrap();
        assert!(px4.contains(
            "\"mav_autopilot\": 12, \"flight_mode\": 393216, \"flight_mode_name\": \"OFFBOARD\""
        ));
        assert!(px4.contains("\"per_tick\": [{\"message\": \"SET_POSITION_TARGET_LOCAL_NED\""));
        assert!(px4.contains("\"per_decision\": []"));
        let ap = s
            .lines()
            .find(|l| l.contains("\"name\": \"ardupilot\""))
            .unwrap();
        assert!(ap.contains("\"names\": [\"ardupilot\", \"arduplane\"]"));
        assert!(ap.contains("\"per_tick\": []"));
        assert!(ap.contains(
            "\"per_decision\": [{\"message\": \"COMMAND_INT\", \"command\": 192, \"name\": \"DO_REPOSITION\"}, \
             {\"message\": \"COMMAND_LONG\", \"command\": 178, \"name\": \"DO_CHANGE_SPEED\"}]"
        ));
        assert!(s.contains("\"default\": \"px4\""));
    }
}

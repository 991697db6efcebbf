//! The mission computer's threat knowledge: the briefing, then what the vehicles'
//! radar-warning receivers report in EMITTER_REPORT ([`crate::dialect`]). One entry per
//! emitter id (the threat's index in the mission's threat list, briefed threats first in
//! briefing order; 0 is the SAM site), [`MAX_THREATS`] in all, in a fixed array.
//!
//! - A report is taken only from a vehicle's autopilot (system 1 or 2, component 1), for an
//!   id below [`MAX_THREATS`] whose kind is the id's (0 the SAM, every other a radar), with
//!   every number finite, a radius above 0 and at most [`MAP_KM`], an error of at least 0,
//!   and a position on the map widened by the sensor's largest error
//!   ([`MAP_MARGIN_KM`]: an emitter at the map's edge is estimated up to that far outside).
//!   A report not newer (`time_boot_ms`) than the last one taken of that emitter from that
//!   vehicle is refused as stale: reordered, duplicated and (unsigned) replayed frames
//!   cannot roll the knowledge back (a rebooted vehicle's reports stay stale until its
//!   clock passes the old one). Anything else is refused with a [`ReportRefusal`] and
//!   changes nothing.
//! - `ACTIVE` puts the emitter at the reported position (a new one, or moved); `INACTIVE`
//!   forgets a radar (the SAM site is always on: refused for id 0).
//! - [`EmitterBook::apply`] writes what is known into the computer's mission state as the
//!   training world's `Knowledge::view` does (the known threats in id order, the target
//!   where the SAM is known to be, their suppression by the jammer), so the one encoder
//!   builds the observation's entity slots from knowledge only. Until a report is taken the
//!   state is left as the briefing made it (a fixed mission is flown exactly as before).
//!
//! What it does not do: sense (the vehicles run `runtime::sensor`), verify signatures (the
//! computer's receive path does, before anything reaches here) or encode.

use crate::briefing::Briefing;
use crate::dialect::{EmitterKind, EmitterState, EMITTER_REPORT_DATA};
use crate::protocol::{AUTOPILOT_COMPID, JAMMER_SYSID, RECON_SYSID};
use runtime::mission::{MissionState, MAP_KM};
use runtime::sensor::RangeClass;
use runtime::threat::MAX_THREATS;
use runtime::{ThreatMap, Vec2};

/// How far outside the map a reported position may lie, km: the sensor's largest position
/// error (a `Far` report).
pub const MAP_MARGIN_KM: f32 = RangeClass::Far.error_km();

/// Why a report was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReportRefusal {
    /// Not from a vehicle's autopilot.
    Sender,
    /// An id at or above [`MAX_THREATS`], a kind that is not the id's, or the SAM site
    /// reported off.
    Id,
    /// A number is not finite.
    NotFinite,
    /// The position is off the map, or the radius or error out of range.
    OffMap,
    /// Not newer than the last report of this emitter taken from this vehicle (reordered,
    /// duplicated or replayed).
    Stale,
}

impl core::fmt::Display for ReportRefusal {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ReportRefusal::Sender => "emitter report not from a vehicle",
            ReportRefusal::Id => "emitter report for an unknown id or of the wrong kind",
            ReportRefusal::NotFinite => "emitter report with a non-finite number",
            ReportRefusal::OffMap => "emitter report off the map or out of range",
            ReportRefusal::Stale => "emitter report older than one already taken",
        })
    }
}

/// What is known of one emitter.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Emitter {
    centre: Vec2,
    radius_km: f32,
}

/// The threats the computer knows, by emitter id (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct EmitterBook {
    known: [Option<Emitter>; MAX_THREATS],
    /// `time_boot_ms` of the last report taken per (vehicle, id): the vehicles' clocks are
    /// their own, so order is judged per vehicle.
    last_ms: [[Option<u32>; MAX_THREATS]; 2],
    /// A report was taken since the last [`EmitterBook::apply`].
    changed: bool,
}

impl EmitterBook {
    /// The briefing's threats, ids 0.. in its order (the SAM site first).
    pub fn briefed(b: &Briefing) -> EmitterBook {
        let mut known = [None; MAX_THREATS];
        for (k, t) in known.iter_mut().zip(b.threats.all()) {
            *k = Some(Emitter {
                centre: t.centre,
                radius_km: t.radius_km,
            });
        }
        EmitterBook {
            known,
            last_ms: [[None; MAX_THREATS]; 2],
            changed: false,
        }
    }

    /// Takes one report from `system_id`/`component_id`, or refuses it (changing nothing).
    pub fn take(
        &mut self,
        system_id: u8,
        component_id: u8,
        d: &EMITTER_REPORT_DATA,
    ) -> Result<(), ReportRefusal> {
        if !(system_id == RECON_SYSID || system_id == JAMMER_SYSID)
            || component_id != AUTOPILOT_COMPID
        {
            return Err(ReportRefusal::Sender);
        }
        let id = usize::from(d.emitter_id);
        let kind_is_ids = match d.kind {
            EmitterKind::EMITTER_KIND_SAM => id == 0,
            EmitterKind::EMITTER_KIND_RADAR => id != 0,
        };
        if id >= MAX_THREATS || !kind_is_ids {
            return Err(ReportRefusal::Id);
        }
        let numbers = [d.north, d.east, d.radius, d.position_error];
        if !numbers.iter().all(|v| v.is_finite()) {
            return Err(ReportRefusal::NotFinite);
        }
        let centre = Vec2::new(d.east / 1000.0, d.north / 1000.0);
        let on_map = |v: f32| (-MAP_MARGIN_KM..=MAP_KM + MAP_MARGIN_KM).contains(&v);
        let radius_km = d.radius / 1000.0;
        if !(on_map(centre.x) && on_map(centre.y))
            || !(radius_km > 0.0 && radius_km <= MAP_KM)
            || d.position_error < 0.0
        {
            return Err(ReportRefusal::OffMap);
        }
        let slot = usize::from(system_id == JAMMER_SYSID);
        if self.last_ms[slot][id].is_some_and(|t| d.time_boot_ms <= t) {
            return Err(ReportRefusal::Stale);
        }
        self.known[id] = match d.state {
            EmitterState::EMITTER_STATE_ACTIVE => Some(Emitter { centre, radius_km }),
            EmitterState::EMITTER_STATE_INACTIVE if id == 0 => return Err(ReportRefusal::Id),
            EmitterState::EMITTER_STATE_INACTIVE => None,
        };
        self.last_ms[slot][id] = Some(d.time_boot_ms);
        self.changed = true;
        Ok(())
    }

    /// Whether a report was taken since the last [`EmitterBook::apply`].
    pub fn changed(&self) -> bool {
        self.changed
    }

    /// The known threats as a map, in id order (the SAM site first). `None` only if the
    /// SAM site is unknown, which [`EmitterBook::briefed`] and [`EmitterBook::take`] rule out.
    pub fn map(&self) -> Option<ThreatMap> {
        let sam = self.known[0]?;
        let mut map = ThreatMap::new(sam.centre, sam.radius_km).ok()?;
        for e in self.known[1..].iter().flatten() {
            // Checked when taken; a full map (more ids than radar slots) cannot occur: the
            // ids stop at MAX_THREATS, one of them the SAM's.
            let _ = map.push_radar(e.centre, e.radius_km);
        }
        Some(map)
    }

    /// Writes what is known into `s` (threats, target, suppression), as the training
    /// world's view does, and clears [`EmitterBook::changed`].
    pub fn apply(&mut self, s: &mut MissionState) {
        self.changed = false;
        let Some(threats) = self.map() else { return };
        s.target = threats.sam().centre;
        s.suppression = threats.suppression(s.jammer.pos);
        s.threats = threats;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::{ThreatKind, Uav};

    fn brief() -> Briefing {
        let target = Vec2::new(80.0, 80.0);
        let mut threats = ThreatMap::new(target, 20.0).unwrap();
        threats.push_radar(Vec2::new(50.0, 50.0), 15.0).unwrap();
        Briefing { target, threats }
    }

    fn report(id: u8, east_km: f32, north_km: f32) -> EMITTER_REPORT_DATA {
        EMITTER_REPORT_DATA {
            time_boot_ms: 1000,
            north: north_km * 1000.0,
            east: east_km * 1000.0,
            radius: 15_000.0,
            position_error: 2000.0,
            emitter_id: id,
            kind: if id == 0 {
                EmitterKind::EMITTER_KIND_SAM
            } else {
                EmitterKind::EMITTER_KIND_RADAR
            },
            state: EmitterState::EMITTER_STATE_ACTIVE,
        }
    }

    fn state(b: &Briefing) -> MissionState {
        let u = |x, y| Uav {
            pos: Vec2::new(x, y),
            psi: 0.0,
            speed_mps: 100.0,
        };
        MissionState::new(u(23.0, 23.0), u(20.0, 20.0), b.target, b.threats.clone())
    }

    #[test]
    fn a_new_radar_and_a_moved_sam_site_become_the_states_threats() {
        let b = brief();
        let mut book = EmitterBook::briefed(&b);
        let mut s = state(&b);
        assert!(!book.changed());
        assert_eq!(book.map().unwrap(), b.threats);
        book.take(1, 1, &report(3, 30.0, 60.0)).unwrap();
        let mut sam = report(0, 85.0, 70.0);
        sam.radius = 20_000.0;
        book.take(2, 1, &sam).unwrap();
        assert!(book.changed());
        book.apply(&mut s);
        assert!(!book.changed());
        let all = s.threats.all();
        assert_eq!(all.len(), 3);
        assert_eq!(
            (all[0].kind, all[0].centre),
            (ThreatKind::Sam, Vec2::new(85.0, 70.0))
        );
        assert_eq!(all[1].centre, Vec2::new(50.0, 50.0));
        assert_eq!(
            (all[2].centre, all[2].radius_km),
            (Vec2::new(30.0, 60.0), 15.0)
        );
        assert_eq!(s.target, Vec2::new(85.0, 70.0));
        // Switched off: forgotten.
        let mut off = report(3, 30.0, 60.0);
        off.state = EmitterState::EMITTER_STATE_INACTIVE;
        off.time_boot_ms = 2000;
        book.take(1, 1, &off).unwrap();
        book.apply(&mut s);
        assert_eq!(s.threats.all().len(), 2);
    }

    #[test]
    fn hostile_reports_are_refused_and_change_nothing() {
        let b = brief();
        let mut book = EmitterBook::briefed(&b);
        let before = book.clone();
        let refused = |book: &mut EmitterBook, sys, comp, d: EMITTER_REPORT_DATA| {
            book.take(sys, comp, &d).unwrap_err()
        };
        for (sys, comp, id, want) in [
            (7, 1, 2, ReportRefusal::Sender),
            (1, 191, 2, ReportRefusal::Sender),
            (1, 1, 9, ReportRefusal::Id),
            (1, 1, 255, ReportRefusal::Id),
        ] {
            assert_eq!(refused(&mut book, sys, comp, report(id, 30.0, 60.0)), want);
        }
        let mut radar_as_sam = report(2, 30.0, 60.0);
        radar_as_sam.kind = EmitterKind::EMITTER_KIND_SAM;
        assert_eq!(refused(&mut book, 1, 1, radar_as_sam), ReportRefusal::Id);
        let mut sam_off = report(0, 80.0, 80.0);
        sam_off.state = EmitterState::EMITTER_STATE_INACTIVE;
        assert_eq!(refused(&mut book, 1, 1, sam_off), ReportRefusal::Id);
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut d = report(2, 30.0, 60.0);
            d.north = bad;
            assert_eq!(refused(&mut book, 1, 1, d), ReportRefusal::NotFinite);
            let mut d = report(2, 30.0, 60.0);
            d.position_error = bad;
            assert_eq!(refused(&mut book, 1, 1, d), ReportRefusal::NotFinite);
        }
        assert_eq!(
            refused(&mut book, 1, 1, report(2, -2.5, 60.0)),
            ReportRefusal::OffMap
        );
        assert_eq!(
            refused(&mut book, 1, 1, report(2, 30.0, 102.5)),
            ReportRefusal::OffMap
        );
        for radius in [0.0, -1.0, 100_001.0] {
            let mut d = report(2, 30.0, 60.0);
            d.radius = radius;
            assert_eq!(refused(&mut book, 1, 1, d), ReportRefusal::OffMap);
        }
        let mut d = report(2, 30.0, 60.0);
        d.position_error = -1.0;
        assert_eq!(refused(&mut book, 1, 1, d), ReportRefusal::OffMap);
        assert_eq!(book, before);
        // Order per vehicle: an older or repeated report of the same emitter is stale; the
        // other vehicle's clock is its own.
        book.take(1, 1, &report(2, 30.0, 60.0)).unwrap();
        let taken = book.clone();
        let mut older = report(2, 31.0, 60.0);
        older.time_boot_ms = 999;
        assert_eq!(
            refused(&mut book, 1, 1, older.clone()),
            ReportRefusal::Stale
        );
        assert_eq!(
            refused(&mut book, 1, 1, report(2, 31.0, 60.0)),
            ReportRefusal::Stale
        );
        assert_eq!(book, taken);
        book.take(2, 1, &older).unwrap();
        // The margin: an estimate up to the sensor's largest error outside is taken.
        let mut edge = report(4, -2.0, 101.9);
        edge.time_boot_ms = 2000;
        book.take(1, 1, &edge).unwrap();
    }

    #[test]
    fn without_a_report_the_state_is_left_as_briefed() {
        let b = brief();
        let mut book = EmitterBook::briefed(&b);
        let mut s = state(&b);
        let before = s.clone();
        book.apply(&mut s);
        assert_eq!(s, before);
    }
}

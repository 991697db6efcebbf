//! Trajectory figures in the style of the paper's Fig. 7: radar and SAM discs (nominal
//! filled, suppressed radius dashed), the reconnaissance ring, both tracks, the points
//! where the recon was exposed, and the outcome in the title. PNG or SVG by extension.

use crate::env::Env;
use crate::pilot::PilotFactory;
use crate::report::DrawError;
use crate::reward::RewardConfig;
use plotters::coord::Shift;
use plotters::prelude::*;
use runtime::mission::{MAP_KM, RING_KM};
use runtime::threat::SUPPRESSED_FACTOR;
use runtime::{Outcome, Vec2};
use std::path::Path;
use world::scenario::{Radar, Scenario, ScenarioError};

/// One flown episode, recorded for drawing.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// Scenario name.
    pub scenario: String,
    /// Episode seed.
    pub seed: u64,
    /// The episode's radars.
    pub radars: Vec<Radar>,
    /// Target (SAM site).
    pub target: Vec2,
    /// Nominal SAM radius, km.
    pub sam_radius_km: f32,
    /// Recon positions, start first.
    pub recon: Vec<Vec2>,
    /// Jammer positions, start first.
    pub jammer: Vec<Vec2>,
    /// Recon positions at exposed steps.
    pub exposed: Vec<Vec2>,
    /// How it ended.
    pub outcome: Option<Outcome>,
    /// Steps flown.
    pub steps: u32,
}

/// Flies episode `seed` and records it.
pub fn fly(
    scenario: &Scenario,
    reward: &RewardConfig,
    make: &PilotFactory,
    seed: u64,
) -> Result<Trajectory, ScenarioError> {
    let mut env = Env::new(scenario.clone(), reward.clone(), seed)?;
    let mut pilot = make();
    pilot.reset(&env);
    let mut t = Trajectory {
        scenario: scenario.name.clone(),
        seed,
        radars: env.radars().to_vec(),
        target: scenario.target,
        sam_radius_km: scenario.sam_radius_km,
        recon: vec![env.state().recon.pos],
        jammer: vec![env.state().jammer.pos],
        exposed: Vec::new(),
        outcome: None,
        steps: 0,
    };
    while !env.done() {
        let r = env.step(pilot.act(&env));
        t.recon.push(env.state().recon.pos);
        t.jammer.push(env.state().jammer.pos);
        if r.events.recon_exposed {
            t.exposed.push(env.state().recon.pos);
        }
    }
    t.outcome = env.outcome();
    t.steps = env.stats().steps;
    Ok(t)
}

fn circle(c: Vec2, r: f32) -> Vec<(f32, f32)> {
    (0..=96)
        .map(|k| {
            let a = k as f32 / 96.0 * std::f32::consts::TAU;
            (c.x + r * a.cos(), c.y + r * a.sin())
        })
        .collect()
}

fn dashed(c: Vec2, r: f32) -> Vec<Vec<(f32, f32)>> {
    let pts = circle(c, r);
    pts.windows(2).step_by(2).map(|w| w.to_vec()).collect()
}

/// Draws a trajectory onto any plotters drawing area (used for single figures and panels).
pub fn draw_on<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &Trajectory,
    title: &str,
) -> Result<(), DrawError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| DrawError(e.to_string());
    area.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(40)
        .build_cartesian_2d(0f32..MAP_KM, 0f32..MAP_KM)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x east (km)")
        .y_desc("y north (km)")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(err)?;
    let radar_fill = RGBColor(220, 60, 60).mix(0.18);
    let sam_fill = RGBColor(230, 140, 20).mix(0.18);
    for r in &t.radars {
        chart
            .draw_series(std::iter::once(Polygon::new(
                circle(r.centre, r.radius_km),
                radar_fill.filled(),
            )))
            .map_err(err)?;
        chart
            .draw_series(
                dashed(r.centre, r.radius_km * SUPPRESSED_FACTOR)
                    .into_iter()
                    .map(|s| PathElement::new(s, RGBColor(200, 40, 40))),
            )
            .map_err(err)?;
    }
    chart
        .draw_series(std::iter::once(Polygon::new(
            circle(t.target, t.sam_radius_km),
            sam_fill.filled(),
        )))
        .map_err(err)?
        .label("SAM (nominal, suppressed dashed)")
        .legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 15, y + 5)],
                RGBColor(230, 140, 20).mix(0.4).filled(),
            )
        });
    chart
        .draw_series(
            dashed(t.target, t.sam_radius_km * SUPPRESSED_FACTOR)
                .into_iter()
                .map(|s| PathElement::new(s, RGBColor(200, 110, 0))),
        )
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            circle(t.target, RING_KM),
            BLUE.mix(0.5).stroke_width(1),
        )))
        .map_err(err)?
        .label("reconnaissance ring")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLUE.mix(0.5)));
    let recon_color = RGBColor(30, 90, 200);
    let jammer_color = RGBColor(20, 150, 60);
    chart
        .draw_series(LineSeries::new(
            t.recon.iter().map(|p| (p.x, p.y)),
            recon_color.stroke_width(2),
        ))
        .map_err(err)?
        .label("reconnaissance UAV")
        .legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 15, y)], recon_color.stroke_width(2))
        });
    chart
        .draw_series(LineSeries::new(
            t.jammer.iter().map(|p| (p.x, p.y)),
            jammer_color.stroke_width(2),
        ))
        .map_err(err)?
        .label("jammer")
        .legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 15, y)], jammer_color.stroke_width(2))
        });
    chart
        .draw_series(
            t.exposed
                .iter()
                .map(|p| Cross::new((p.x, p.y), 4, RED.stroke_width(2))),
        )
        .map_err(err)?
        .label("recon exposed")
        .legend(|(x, y)| Cross::new((x + 7, y), 4, RED.stroke_width(2)));
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (t.target.x, t.target.y),
            7,
            BLACK.filled(),
        )))
        .map_err(err)?;
    for (track, c) in [(&t.recon, recon_color), (&t.jammer, jammer_color)] {
        if let Some(p) = track.first() {
            chart
                .draw_series(std::iter::once(Circle::new((p.x, p.y), 5, c.filled())))
                .map_err(err)?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The standard title of a trajectory figure.
pub fn title(t: &Trajectory) -> String {
    let outcome = t.outcome.map(|o| o.name()).unwrap_or("running");
    format!(
        "{}  seed {}: {} after {} steps",
        t.scenario, t.seed, outcome, t.steps
    )
}

/// Draws `panels` trajectories side by side (one row) into `out`, PNG or SVG by extension,
/// written atomically.
pub fn save_trajectories(out: &Path, panels: &[(Trajectory, String)]) -> Result<(), DrawError> {
    let size = (800 * panels.len().max(1) as u32, 800);
    crate::report::save_figure(
        out,
        |p| {
            let root = BitMapBackend::new(p, size).into_drawing_area();
            draw_panels(&root, panels)?;
            root.present().map_err(|e| DrawError(e.to_string()))
        },
        |p| {
            let root = SVGBackend::new(p, size).into_drawing_area();
            draw_panels(&root, panels)?;
            root.present().map_err(|e| DrawError(e.to_string()))
        },
    )
}

/// Draws trajectories side by side, one panel each.
pub fn draw_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[(Trajectory, String)],
) -> Result<(), DrawError> {
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (area, (t, title)) in areas.iter().zip(panels) {
        draw_on(area, t, title)?;
    }
    Ok(())
}

//! Trajectory figures in the style of the paper's Fig. 7: radar and SAM discs (nominal
//! filled, suppressed radius dashed), the reconnaissance ring, both tracks, the points
//! where the recon was exposed, and the outcome in the title. PNG or SVG by extension.

use crate::env::Env;
use crate::pilot::PilotFactory;
use crate::report::{DrawError, Legend, Swatch};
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

/// How much a legend box of `w` x `h` pixels at each corner of a `pw` x `ph` plot of the map
/// would cover, for [`draw_on`]: tracks, exposure marks, starts and the target count 1000
/// per point (they must stay visible), threat discs and the ring 1 per sampled pixel.
/// Corners in the order tried: upper left, upper right, lower left, lower right.
fn legend_corner_cost(t: &Trajectory, (pw, ph): (i32, i32), (w, h): (i32, i32)) -> [u64; 4] {
    let m = 6;
    let px = |p: Vec2| (p.x / MAP_KM * pw as f32, (1.0 - p.y / MAP_KM) * ph as f32);
    let rects = [
        (m, m),
        (pw - w - m, m),
        (m, ph - h - m),
        (pw - w - m, ph - h - m),
    ]
    .map(|(x, y)| {
        (
            x as f32 - 4.0,
            y as f32 - 4.0,
            (x + w) as f32 + 4.0,
            (y + h) as f32 + 4.0,
        )
    });
    let points: Vec<Vec2> = t
        .recon
        .iter()
        .chain(&t.jammer)
        .chain(&t.exposed)
        .copied()
        .chain(std::iter::once(t.target))
        .collect();
    let to_km = |x: f32, y: f32| Vec2::new(x / pw as f32 * MAP_KM, (1.0 - y / ph as f32) * MAP_KM);
    rects.map(|(x0, y0, x1, y1)| {
        let hits = points
            .iter()
            .map(|&p| px(p))
            .filter(|&(x, y)| x >= x0 && x <= x1 && y >= y0 && y <= y1)
            .count() as u64;
        let mut area = 0u64;
        let mut y = y0;
        while y <= y1 {
            let mut x = x0;
            while x <= x1 {
                let q = to_km(x, y);
                let inside = t
                    .radars
                    .iter()
                    .any(|r| (q - r.centre).norm() <= r.radius_km)
                    || (q - t.target).norm() <= RING_KM;
                area += u64::from(inside);
                x += 4.0;
            }
            y += 4.0;
        }
        1000 * hits + area
    })
}

/// Draws a trajectory onto any plotters drawing area (used for single figures and panels).
/// The legend goes into the corner of the map it covers least: no track point, if any
/// corner is free of them, and then as little threat area as possible.
pub fn draw_on<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t: &Trajectory,
    title: &str,
) -> Result<(), DrawError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| DrawError(e.to_string());
    area.fill(&WHITE).map_err(err)?;
    // Small panels (experiment grids) get smaller text: 14 px, not 12 or 13, see Legend.
    let large = area.dim_in_pixel().0 >= 500;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", if large { 20 } else { 14 }))
        .margin(10)
        .margin_right(20)
        .x_label_area_size(35)
        .y_label_area_size(40)
        .build_cartesian_2d(0f32..MAP_KM, 0f32..MAP_KM)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x east (km)")
        .y_desc("y north (km)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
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
        .map_err(err)?;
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
        .map_err(err)?;
    let recon_color = RGBColor(30, 90, 200);
    let jammer_color = RGBColor(20, 150, 60);
    chart
        .draw_series(LineSeries::new(
            t.recon.iter().map(|p| (p.x, p.y)),
            recon_color.stroke_width(2),
        ))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            t.jammer.iter().map(|p| (p.x, p.y)),
            jammer_color.stroke_width(2),
        ))
        .map_err(err)?;
    chart
        .draw_series(
            t.exposed
                .iter()
                .map(|p| Cross::new((p.x, p.y), 4, RED.stroke_width(2))),
        )
        .map_err(err)?;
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
    let all = [
        (
            "radar (suppressed radius dashed)",
            Swatch::Fill(RGBColor(220, 60, 60).mix(0.35)),
        ),
        (
            "SAM (suppressed radius dashed)",
            Swatch::Fill(RGBColor(230, 140, 20).mix(0.4)),
        ),
        ("reconnaissance ring", Swatch::Line(BLUE.mix(0.5), 1)),
        ("reconnaissance UAV", Swatch::Line(recon_color.to_rgba(), 2)),
        ("jammer UAV", Swatch::Line(jammer_color.to_rgba(), 2)),
        ("recon exposed", Swatch::Cross(RED.to_rgba())),
    ];
    // A small panel names only the tracks and the exposure marks, so that its legend fits
    // in a free corner.
    let small = [
        ("recon", all[3].1),
        ("jammer", all[4].1),
        ("exposed", all[5].1),
    ];
    let plot = chart.plotting_area().strip_coord_spec();
    let (pw, ph) = plot.dim_in_pixel();
    let legend = if large {
        Legend {
            items: &all,
            font_px: Legend::LARGE,
            horizontal: false,
        }
    } else {
        Legend {
            items: &small,
            font_px: Legend::SMALL,
            horizontal: false,
        }
    };
    let (w, h) = legend.size(&plot);
    let (pw, ph) = (pw as i32, ph as i32);
    let cost = legend_corner_cost(t, (pw, ph), (w, h));
    let best = (0..4).min_by_key(|&k| cost[k]).unwrap_or(0);
    let m = 6;
    let at = [
        (m, m),
        (pw - w - m, m),
        (m, ph - h - m),
        (pw - w - m, ph - h - m),
    ][best];
    legend.draw(&plot, at)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_corner_is_one_no_track_crosses() {
        let s = Scenario::by_name("paper-3").unwrap();
        // A track along the top edge, left to right: both upper corners are taken.
        let top: Vec<Vec2> = (0..=100).map(|k| Vec2::new(k as f32, 95.0)).collect();
        let t = Trajectory {
            scenario: s.name.clone(),
            seed: 0,
            radars: Vec::new(),
            target: Vec2::new(50.0, 50.0),
            sam_radius_km: s.sam_radius_km,
            recon: top.clone(),
            jammer: top,
            exposed: Vec::new(),
            outcome: None,
            steps: 0,
        };
        let cost = legend_corner_cost(&t, (700, 700), (230, 130));
        assert!(cost[0] >= 1000 && cost[1] >= 1000, "{cost:?}");
        assert!(cost[2] < 1000 && cost[3] < 1000, "{cost:?}");
    }
}

//! Experiment outputs in the paper's shapes: learning curves with mean ± std bands over
//! seeds (Fig. 6), the metrics table over radar counts, and metric-versus-radar-count
//! panels (Fig. 9). CSV and Markdown for reading, PNG or SVG for looking.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use world::metrics::Summary;

/// A figure could not be drawn or written: the plotting backend's message, or the file and
/// the I/O error.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct DrawError(pub String);

/// Text from files made safe to print on a terminal (its home is world's, beside the
/// one-line errors that use it).
pub use world::terminal::terminal_safe;

/// How a legend entry is drawn.
#[derive(Clone, Copy, Debug)]
pub enum Swatch {
    /// A filled square (an area such as a threat disc).
    Fill(RGBAColor),
    /// A line of this width (a track or a ring).
    Line(RGBAColor, u32),
    /// A cross (a marker).
    Cross(RGBAColor),
}

/// A legend drawn by hand rather than by plotters' series labels, so that a figure can put
/// it where it covers nothing (beside the chart, or a free corner) and size it first.
///
/// Text: the bitmap backend's rasterizer drops most of a `j` of the sans-serif font at 12
/// and 13 px and, depending on where it falls, at 11 ("jammer" came out as ",ammer"); 14 to
/// 26 px draw it whole, and so does the monospace font at every size tried (11..16). So a
/// [`Legend::LARGE`] legend is sans-serif at 14 px and a [`Legend::SMALL`] one (small
/// panels) monospace at 11 px.
pub struct Legend<'a> {
    /// Entries, top to bottom (or left to right).
    pub items: &'a [(&'a str, Swatch)],
    /// Font size, px.
    pub font_px: u32,
    /// One row of entries instead of one column.
    pub horizontal: bool,
}

impl Legend<'_> {
    /// Font size of legends in small panels.
    pub const SMALL: u32 = 11;
    /// Font size of legends in full-size figures.
    pub const LARGE: u32 = 14;
    const SWATCH: i32 = 18;

    fn font(&self) -> TextStyle<'static> {
        let family = if self.font_px < Self::LARGE {
            FontFamily::Monospace
        } else {
            FontFamily::SansSerif
        };
        TextStyle::from((family, self.font_px).into_font())
    }

    fn pad(&self) -> i32 {
        self.font_px as i32 / 2 + 2
    }

    fn row_h(&self) -> i32 {
        self.font_px as i32 + 6
    }

    fn entry_w<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, label: &str) -> i32 {
        let text_w = area
            .estimate_text_size(label, &self.font())
            .map(|(w, _)| w as i32)
            .unwrap_or(label.len() as i32 * self.font_px as i32 * 6 / 10);
        Self::SWATCH + 6 + text_w
    }

    /// Width and height in pixels.
    pub fn size<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> (i32, i32) {
        let widths = self.items.iter().map(|(l, _)| self.entry_w(area, l));
        let gap = 2 * self.pad();
        let (w, h) = if self.horizontal {
            let n = self.items.len() as i32;
            (widths.sum::<i32>() + gap * (n - 1).max(0), self.row_h())
        } else {
            (
                widths.max().unwrap_or(0),
                self.row_h() * self.items.len() as i32,
            )
        };
        (w + 2 * self.pad(), h + 2 * self.pad())
    }

    /// Draws the legend with its top-left corner at `at` (pixels of `area`).
    pub fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        at: (i32, i32),
    ) -> Result<(), DrawError> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| DrawError(e.to_string());
        let (w, h) = self.size(area);
        let (x0, y0) = at;
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + w, y0 + h)],
            WHITE.mix(0.9).filled(),
        ))
        .map_err(err)?;
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + w, y0 + h)],
            BLACK.mix(0.3),
        ))
        .map_err(err)?;
        let font = self.font();
        let (mut x, mut y) = (x0 + self.pad(), y0 + self.pad());
        for (label, swatch) in self.items {
            let mid = y + self.row_h() / 2;
            let s = Self::SWATCH;
            match *swatch {
                Swatch::Fill(c) => area.draw(&Rectangle::new(
                    [(x, mid - 5), (x + s, mid + 5)],
                    c.filled(),
                )),
                Swatch::Line(c, width) => area.draw(&PathElement::new(
                    vec![(x, mid), (x + s, mid)],
                    c.stroke_width(width),
                )),
                Swatch::Cross(c) => area.draw(&Cross::new((x + s / 2, mid), 4, c.stroke_width(2))),
            }
            .map_err(err)?;
            let text_h = self.font_px as i32;
            area.draw(&Text::new(
                label.to_string(),
                (x + s + 6, mid - text_h / 2),
                font.clone(),
            ))
            .map_err(err)?;
            if self.horizontal {
                x += self.entry_w(area, label) + 2 * self.pad();
            } else {
                y += self.row_h();
            }
        }
        Ok(())
    }
}

/// A tick label for a count of environment steps: `0`, `500`, `50k`, `1.5M`.
pub fn steps_label(v: f64) -> String {
    let trim = |x: f64| {
        let s = format!("{x:.1}");
        s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
    };
    let a = v.abs();
    if a >= 1e6 {
        format!("{}M", trim(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim(v / 1e3))
    } else {
        format!("{v:.0}")
    }
}

/// A tick label with as many decimals as a tick spacing of `span / 10` needs (none for a
/// span of 10 or more).
pub fn value_label(v: f64, span: f64) -> String {
    let digits = if span >= 10.0 {
        0
    } else if span >= 1.0 {
        1
    } else {
        2
    };
    let s = format!("{v:.digits$}");
    // No "-0".
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// One training run's learning curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// Algorithm name (`ppo`, `a2c`, ...).
    pub algo: String,
    /// Training seed.
    pub seed: u64,
    /// `(environment steps, mean episode return)` points, steps increasing.
    pub points: Vec<(u64, f64)>,
}

/// Writes curves as long-format CSV: `algo,seed,steps,mean_return`.
pub fn curves_csv(curves: &[Curve]) -> String {
    let mut s = String::from("algo,seed,steps,mean_return\n");
    for c in curves {
        for (steps, r) in &c.points {
            let _ = writeln!(s, "{},{},{},{:.6}", c.algo, c.seed, steps, r);
        }
    }
    s
}

/// The value of a piecewise-linear curve at `x` (held constant beyond its ends).
fn interpolate(points: &[(u64, f64)], x: u64) -> Option<f64> {
    let first = points.first()?;
    if x <= first.0 {
        return Some(first.1);
    }
    for w in points.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if x <= x1 {
            let t = if x1 > x0 {
                (x - x0) as f64 / (x1 - x0) as f64
            } else {
                1.0
            };
            return Some(y0 + t * (y1 - y0));
        }
    }
    points.last().map(|p| p.1)
}

/// Mean and (population) standard deviation across the seeds of one algorithm, on a common
/// grid of `n` step values from 0 to the shortest run's last step.
pub fn band(curves: &[&Curve], n: usize) -> Vec<(u64, f64, f64)> {
    let end = curves
        .iter()
        .filter_map(|c| c.points.last().map(|p| p.0))
        .min()
        .unwrap_or(0);
    if curves.is_empty() || n < 2 || end == 0 {
        return Vec::new();
    }
    (0..n)
        .map(|i| {
            let x = end * i as u64 / (n as u64 - 1);
            let ys: Vec<f64> = curves
                .iter()
                .filter_map(|c| interpolate(&c.points, x))
                .collect();
            let mean = ys.iter().sum::<f64>() / ys.len() as f64;
            let var = ys.iter().map(|y| (y - mean) * (y - mean)).sum::<f64>() / ys.len() as f64;
            (x, mean, var.sqrt())
        })
        .collect()
}

/// `(steps, mean, std)` points of one algorithm's band.
type Band = Vec<(u64, f64, f64)>;

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(90, 90, 90),
];

/// One legend entry per algorithm, in the palette's colour of its index.
fn algo_swatches(algos: &[String]) -> Vec<(String, Swatch)> {
    algos
        .iter()
        .enumerate()
        .map(|(k, a)| {
            let c = PALETTE[k % PALETTE.len()];
            (a.to_uppercase(), Swatch::Line(c.to_rgba(), 2))
        })
        .collect()
}

fn algos_in_order(names: impl Iterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        if !out.contains(&n) {
            out.push(n);
        }
    }
    out
}

fn draw_convergence<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    curves: &[Curve],
) -> Result<(), DrawError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| DrawError(e.to_string());
    root.fill(&WHITE).map_err(err)?;
    let algos = algos_in_order(curves.iter().map(|c| c.algo.clone()));
    let bands: Vec<(String, Band)> = algos
        .iter()
        .map(|a| {
            let cs: Vec<&Curve> = curves.iter().filter(|c| &c.algo == a).collect();
            (a.clone(), band(&cs, 200))
        })
        .collect();
    let x_max = bands
        .iter()
        .flat_map(|(_, b)| b.last().map(|p| p.0))
        .max()
        .unwrap_or(1)
        .max(1);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, b) in &bands {
        for &(_, m, s) in b {
            lo = lo.min(m - s);
            hi = hi.max(m + s);
        }
    }
    if !lo.is_finite() || !hi.is_finite() || hi <= lo {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = 0.05 * (hi - lo);
    let span = hi - lo + 2.0 * pad;
    let items = algo_swatches(&algos);
    let labels: Vec<(&str, Swatch)> = items.iter().map(|(l, s)| (l.as_str(), *s)).collect();
    let legend = Legend {
        items: &labels,
        font_px: Legend::LARGE,
        horizontal: false,
    };
    // The legend goes beside the chart, where it covers no curve.
    let (legend_w, _) = legend.size(root);
    let (root_w, _) = root.dim_in_pixel();
    let (chart_area, legend_area) = root.split_horizontally(root_w as i32 - legend_w - 24);
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(
            "Convergence: mean episode return, mean ± std over seeds",
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..x_max as f64, (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc("mean episode return")
        .x_label_formatter(&|v| steps_label(*v))
        .y_label_formatter(&|v| value_label(*v, span))
        .draw()
        .map_err(err)?;
    for (k, (_, b)) in bands.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let upper = b.iter().map(|&(x, m, s)| (x as f64, m + s));
        let lower = b.iter().rev().map(|&(x, m, s)| (x as f64, m - s));
        let poly: Vec<(f64, f64)> = upper.chain(lower).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(poly, color.mix(0.2).filled())))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                b.iter().map(|&(x, m, _)| (x as f64, m)),
                color.stroke_width(2),
            ))
            .map_err(err)?;
    }
    legend.draw(&legend_area, (4, 60))?;
    root.present().map_err(err)
}

/// One row of the generalisation table.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Algorithm or `planner`.
    pub algo: String,
    /// Number of radars.
    pub radars: usize,
    /// Metrics over the evaluation episodes.
    pub summary: Summary,
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}"))
        .unwrap_or_else(|| "-".into())
}

/// The table as CSV: `algo,scenario,radars,episodes,mcr_pct,rt_pct,prc_pct,fl_km,fl_ratio,mean_steps`
/// (empty fields where there was no successful episode).
pub fn table_csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "algo,scenario,radars,episodes,mcr_pct,rt_pct,prc_pct,fl_km,fl_ratio,mean_steps\n",
    );
    for r in rows {
        let m = &r.summary;
        let o = |v: Option<f64>| v.map(|x| format!("{x:.4}")).unwrap_or_default();
        let _ = writeln!(
            s,
            "{},{},{},{},{:.2},{:.4},{:.4},{},{},{:.2}",
            r.algo,
            m.scenario,
            r.radars,
            m.episodes,
            m.mcr_pct,
            m.rt_pct,
            m.prc_pct,
            o(m.fl_km),
            o(m.fl_ratio),
            m.mean_steps
        );
    }
    s
}

/// The table as Markdown, one row per algorithm and radar count.
pub fn table_md(rows: &[Row]) -> String {
    let mut s = String::from("| algorithm | scenario | radars | MCR % | RT % | PRC % | FL km | FL ratio | mean steps |\n");
    s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in rows {
        let m = &r.summary;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.1} | {:.2} | {:.2} | {} | {} | {:.1} |",
            r.algo,
            m.scenario,
            r.radars,
            m.mcr_pct,
            m.rt_pct,
            m.prc_pct,
            opt(m.fl_km, 1),
            opt(m.fl_ratio, 3),
            m.mean_steps
        );
    }
    s
}

fn draw_metrics<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    rows: &[Row],
) -> Result<(), DrawError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| DrawError(e.to_string());
    root.fill(&WHITE).map_err(err)?;
    let algos = algos_in_order(rows.iter().map(|r| r.algo.clone()));
    let r_min = rows.iter().map(|r| r.radars).min().unwrap_or(1) as f64;
    let r_max = (rows.iter().map(|r| r.radars).max().unwrap_or(4) as f64).max(r_min + 1.0);
    type Metric = fn(&Summary) -> Option<f64>;
    let panels: [(&str, Metric); 4] = [
        ("MCR %", |m| Some(m.mcr_pct)),
        ("RT %", |m| Some(m.rt_pct)),
        ("PRC %", |m| Some(m.prc_pct)),
        ("FL km", |m| m.fl_km),
    ];
    let items = algo_swatches(&algos);
    let labels: Vec<(&str, Swatch)> = items.iter().map(|(l, s)| (l.as_str(), *s)).collect();
    let legend = Legend {
        items: &labels,
        font_px: Legend::LARGE,
        horizontal: true,
    };
    // One legend for the four panels, in a strip above them where it covers no line.
    let (legend_w, legend_h) = legend.size(root);
    let (root_w, _) = root.dim_in_pixel();
    let (strip, panels_area) = root.split_vertically(legend_h + 12);
    legend.draw(&strip, (((root_w as i32 - legend_w) / 2).max(0), 6))?;
    let integer = |v: &f64| {
        if (v - v.round()).abs() < 1e-9 {
            format!("{v:.0}")
        } else {
            String::new()
        }
    };
    for (area, (name, f)) in panels_area.split_evenly((2, 2)).iter().zip(panels) {
        let values: Vec<f64> = rows.iter().filter_map(|r| f(&r.summary)).collect();
        let hi = values.iter().cloned().fold(0.0f64, f64::max);
        let hi = if hi <= 0.0 { 1.0 } else { hi * 1.1 };
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d((r_min - 0.2)..(r_max + 0.2), 0f64..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("radars")
            .x_labels(5)
            .x_label_formatter(&integer)
            .y_label_formatter(&|v| value_label(*v, hi))
            .draw()
            .map_err(err)?;
        for (k, algo) in algos.iter().enumerate() {
            let color = PALETTE[k % PALETTE.len()];
            let mut pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| &r.algo == algo)
                .filter_map(|r| f(&r.summary).map(|v| (r.radars as f64, v)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)
}

/// `(label, [(radars, MCR %)])` of one policy in [`save_mcr_by_radars`].
pub type McrSeries = (String, Vec<(usize, f64)>);

fn draw_mcr_by_radars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[McrSeries],
    title: &str,
) -> Result<(), DrawError> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| DrawError(e.to_string());
    root.fill(&WHITE).map_err(err)?;
    let counts = series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0));
    let r_min = counts.clone().min().unwrap_or(1) as f64;
    let r_max = (counts.max().unwrap_or(8) as f64).max(r_min + 1.0);
    // The planner (the reference) in black with square markers, the policies in the palette.
    let style = |k: usize, label: &str| {
        if label == "planner" {
            RGBColor(0, 0, 0)
        } else {
            PALETTE[k % PALETTE.len()]
        }
    };
    let items: Vec<(String, Swatch)> = series
        .iter()
        .enumerate()
        .map(|(k, (l, _))| (l.clone(), Swatch::Line(style(k, l).to_rgba(), 3)))
        .collect();
    let labels: Vec<(&str, Swatch)> = items.iter().map(|(l, s)| (l.as_str(), *s)).collect();
    let legend = Legend {
        items: &labels,
        font_px: 16,
        horizontal: false,
    };
    // The legend goes beside the chart, where it covers no line.
    let (legend_w, _) = legend.size(root);
    let (root_w, _) = root.dim_in_pixel();
    let (chart_area, legend_area) = root.split_horizontally(root_w as i32 - legend_w - 24);
    let integer = |v: &f64| {
        if (v - v.round()).abs() < 1e-9 {
            format!("{v:.0}")
        } else {
            String::new()
        }
    };
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(64)
        .build_cartesian_2d((r_min - 0.3)..(r_max + 0.3), 0f64..105f64)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("radars in the belt")
        .y_desc("mission complete rate (MCR) %")
        .x_labels((r_max - r_min) as usize + 1)
        .x_label_formatter(&integer)
        .y_labels(12)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(err)?;
    for (k, (label, pts)) in series.iter().enumerate() {
        let color = style(k, label);
        let mut pts: Vec<(f64, f64)> = pts.iter().map(|&(n, v)| (n as f64, v)).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(3)))
            .map_err(err)?;
        if label == "planner" {
            chart
                .draw_series(pts.iter().map(|&(x, y)| {
                    EmptyElement::at((x, y)) + Rectangle::new([(-5, -5), (5, 5)], color.filled())
                }))
                .map_err(err)?;
        } else {
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 5, color.filled())))
                .map_err(err)?;
        }
    }
    legend.draw(&legend_area, (4, 70))?;
    root.present().map_err(err)
}

/// Saves MCR against radar count, one line per policy and the planner (the paper's Fig. 8
/// in our terms, `trainer bench --plot`).
pub fn save_mcr_by_radars(out: &Path, series: &[McrSeries], title: &str) -> Result<(), DrawError> {
    let size = (1100, 700);
    save_figure(
        out,
        |p| {
            draw_mcr_by_radars(
                &BitMapBackend::new(p, size).into_drawing_area(),
                series,
                title,
            )
        },
        |p| draw_mcr_by_radars(&SVGBackend::new(p, size).into_drawing_area(), series, title),
    )
}

/// Renders a figure into `out`, PNG or SVG by its extension, atomically: the drawing goes
/// to a temporary file beside it (with the same extension, which the bitmap encoder reads),
/// then is renamed over `out`. The temporary file is created here first, so that a place
/// that cannot be written is reported as the I/O error it is (the bitmap backend would
/// report it in its `Debug` form), and it is removed again when drawing fails.
pub fn save_figure(
    out: &Path,
    draw_png: impl FnOnce(&Path) -> Result<(), DrawError>,
    draw_svg: impl FnOnce(&Path) -> Result<(), DrawError>,
) -> Result<(), DrawError> {
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let png = match ext.as_str() {
        "png" => true,
        "svg" => false,
        _ => {
            return Err(DrawError(format!(
                "{}: figures must end in .png or .svg",
                out.display()
            )))
        }
    };
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| DrawError(format!("{}: {e}", dir.display())))?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".tmp{}.{}", std::process::id(), name));
    let failed = |e: String| {
        let _ = std::fs::remove_file(&tmp);
        DrawError(format!("{}: {e}", out.display()))
    };
    std::fs::File::create(&tmp).map_err(|e| failed(format!("writing {}: {e}", tmp.display())))?;
    let drawn = if png { draw_png(&tmp) } else { draw_svg(&tmp) };
    drawn.map_err(|e| failed(e.0))?;
    std::fs::rename(&tmp, out).map_err(|e| failed(e.to_string()))
}

/// Saves the convergence figure (Fig. 6 style).
pub fn save_convergence(out: &Path, curves: &[Curve]) -> Result<(), DrawError> {
    let size = (1000, 650);
    save_figure(
        out,
        |p| draw_convergence(&BitMapBackend::new(p, size).into_drawing_area(), curves),
        |p| draw_convergence(&SVGBackend::new(p, size).into_drawing_area(), curves),
    )
}

/// Saves the metrics-versus-radar-count figure (Fig. 9 style).
pub fn save_metrics(out: &Path, rows: &[Row]) -> Result<(), DrawError> {
    let size = (1100, 850);
    save_figure(
        out,
        |p| draw_metrics(&BitMapBackend::new(p, size).into_drawing_area(), rows),
        |p| draw_metrics(&SVGBackend::new(p, size).into_drawing_area(), rows),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(algo: &str, seed: u64, pts: &[(u64, f64)]) -> Curve {
        Curve {
            algo: algo.into(),
            seed,
            points: pts.to_vec(),
        }
    }

    #[test]
    fn tick_labels_are_short() {
        let got: Vec<String> = [0.0, 500.0, 50_000.0, 1_500.0, 2_000_000.0, 16_500_000.0]
            .map(steps_label)
            .to_vec();
        assert_eq!(got, ["0", "500", "50k", "1.5k", "2M", "16.5M"]);
        assert_eq!(value_label(-10.0, 90.0), "-10");
        assert_eq!(value_label(-0.0, 90.0), "0");
        assert_eq!(value_label(0.25, 0.8), "0.25");
        assert_eq!(value_label(2.5, 5.0), "2.5");
    }

    #[test]
    fn band_is_mean_and_std_on_a_common_grid() {
        let a = curve("ppo", 0, &[(0, 0.0), (100, 10.0)]);
        let b = curve("ppo", 1, &[(0, 2.0), (50, 2.0), (200, 2.0)]);
        let band = band(&[&a, &b], 3);
        // Grid 0, 50, 100 (the shorter run ends at 100).
        assert_eq!(band.iter().map(|p| p.0).collect::<Vec<_>>(), [0, 50, 100]);
        // At 50: a = 5, b = 2 -> mean 3.5, std 1.5.
        assert!((band[1].1 - 3.5).abs() < 1e-12 && (band[1].2 - 1.5).abs() < 1e-12);
        // At 100: a = 10, b = 2 -> mean 6, std 4.
        assert!((band[2].1 - 6.0).abs() < 1e-12 && (band[2].2 - 4.0).abs() < 1e-12);
    }

    #[test]
    fn csv_and_markdown_golden() {
        let c = curves_csv(&[curve("a2c", 2, &[(2048, -1.5)])]);
        assert_eq!(c, "algo,seed,steps,mean_return\na2c,2,2048,-1.500000\n");
        let summary = Summary::of("paper-2", &[]);
        let rows = [Row {
            algo: "planner".into(),
            radars: 2,
            summary,
        }];
        let md = table_md(&rows);
        assert!(
            md.ends_with("| planner | paper-2 | 2 | 0.0 | 0.00 | 0.00 | - | - | 0.0 |\n"),
            "{md}"
        );
        let csv = table_csv(&rows);
        assert_eq!(
            csv.lines().nth(1).unwrap(),
            "planner,paper-2,2,0,0.00,0.0000,0.0000,,,0.00"
        );
    }

    #[test]
    fn a_figure_that_cannot_be_written_is_a_one_line_io_error_naming_the_file() {
        let dir = std::env::temp_dir().join(format!("report-unwritable-{}", std::process::id()));
        // A directory where the temporary file would go: the bitmap encoder used to report
        // `ImageError(IoError(Os { code: 21, kind: IsADirectory, .. }))`.
        let tmp = dir.join(format!(".tmp{}.c.png", std::process::id()));
        std::fs::create_dir_all(&tmp).unwrap();
        let curves = [curve("ppo", 0, &[(0, 0.0), (100, 5.0)])];
        let out = dir.join("c.png");
        let e = save_convergence(&out, &curves).unwrap_err().to_string();
        assert!(e.starts_with(&out.display().to_string()), "{e}");
        assert!(
            e.contains("directory") && !e.contains("Os {") && !e.contains('\n'),
            "{e}"
        );
        assert!(!out.exists());
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn figures_are_written_as_png_and_bad_extensions_rejected() {
        let dir = std::env::temp_dir().join(format!("report-{}", std::process::id()));
        let curves = [
            curve("ppo", 0, &[(0, 0.0), (100, 5.0)]),
            curve("ppo", 1, &[(0, 1.0), (100, 4.0)]),
        ];
        let out = dir.join("c.png");
        save_convergence(&out, &curves).unwrap();
        assert_eq!(&std::fs::read(&out).unwrap()[..4], b"\x89PNG");
        let rows = [1usize, 2].map(|n| Row {
            algo: "planner".into(),
            radars: n,
            summary: Summary::of("x", &[]),
        });
        save_metrics(&dir.join("m.svg"), &rows).unwrap();
        assert!(std::fs::read_to_string(dir.join("m.svg"))
            .unwrap()
            .contains("<svg"));
        assert!(save_metrics(&dir.join("m.gif"), &rows).is_err());
        let series = vec![
            (
                "models/default.bin".to_string(),
                vec![(1, 99.0), (2, 90.0), (3, 60.0)],
            ),
            (
                "planner".to_string(),
                vec![(1, 100.0), (2, 100.0), (3, 100.0)],
            ),
        ];
        save_mcr_by_radars(&dir.join("b.png"), &series, "bench").unwrap();
        assert_eq!(&std::fs::read(dir.join("b.png")).unwrap()[..4], b"\x89PNG");
        save_mcr_by_radars(&dir.join("b.svg"), &series, "bench").unwrap();
        assert!(std::fs::read_to_string(dir.join("b.svg"))
            .unwrap()
            .contains("planner"));
        let _ = std::fs::remove_dir_all(dir);
    }
}

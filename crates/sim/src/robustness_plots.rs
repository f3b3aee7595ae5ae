//! PNG figures of the robustness campaign: position RMSE against the disturbance scale,
//! success rate by scale, the survival curve against the rotors' torque authority, and the
//! adaptive estimates over a long flight.
//!
//! Drawn with the shared chart setup of the paper figures (`chart`): the embedded font,
//! the same colours per controller, the same axis and legend styles.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::chart::{
    FONT, PlotResult, builder, canvas, color, line_legend, style_legend, style_mesh,
};
use crate::long_flight::{Law, LongFlight};
use crate::run::ControllerKind;
use crate::scenario::Scenario;
use crate::sweep::{SweepResult, authority_crossings, channel_name, slot, survival_bins};

/// `rmse_vs_scale.png`: Monte Carlo position RMSE of the runs in control (dots) and the
/// scale grid of the base scenario (lines, drawn while in control), both controllers, log
/// scale from 1 mm.
pub fn rmse_vs_scale(path: &Path, result: &SweepResult, max_scale: f64) -> PlotResult {
    let root = canvas(path, (1000, 650))?;
    let values = result
        .runs
        .iter()
        .flat_map(|r| r.outcomes.iter())
        .filter(|o| o.in_control)
        .map(|o| o.position_rmse)
        .chain(
            result
                .grid
                .iter()
                .flat_map(|g| g.outcomes.iter())
                .filter(|o| o.in_control)
                .map(|o| o.position_rmse),
        )
        .filter(|v| v.is_finite() && *v > 0.0);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0_f64);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    // The undisturbed runs have a near-zero RMSE; the axis starts at 1 mm.
    lo = lo.max(1e-3);
    if !(lo.is_finite() && hi > lo) {
        (lo, hi) = (1e-3, 1.0);
    }
    let mut chart = builder(&root, "Position RMSE vs disturbance scale (× Table II)", 22)
        .build_cartesian_2d(0.0..max_scale, (lo * 0.8..hi * 1.25).log_scale())?;
    let mut mesh = chart.configure_mesh();
    style_mesh(&mut mesh, "disturbance scale", "position RMSE [m]");
    mesh.draw()?;
    for c in ControllerKind::BOTH {
        let col = color(c);
        let dots = result
            .runs
            .iter()
            .map(|r| (r.perturbation.scale, &r.outcomes[slot(c)]))
            .filter(|(_, o)| o.in_control && o.position_rmse >= lo)
            .map(|(s, o)| Circle::new((s, o.position_rmse), 2, col.mix(0.45).filled()));
        chart
            .draw_series(dots)?
            .label(format!("{} Monte Carlo (in control)", c.label()))
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, col.filled()));
        for (actuator, dashed) in [(false, false), (true, true)] {
            let points: Vec<(f64, f64)> = result
                .grid
                .iter()
                .filter(|g| g.actuator == actuator && g.outcomes[slot(c)].in_control)
                .map(|g| (g.scale, g.outcomes[slot(c)].position_rmse))
                .filter(|p| p.1 >= lo)
                .collect();
            let style = col.stroke_width(3);
            let label = format!(
                "{} base scenario{}",
                c.label(),
                if actuator { ", rotor model" } else { "" }
            );
            let anno = if dashed {
                chart.draw_series(DashedLineSeries::new(points, 9, 6, style))?
            } else {
                chart.draw_series(LineSeries::new(points, style))?
            };
            anno.label(label).legend(line_legend(col, 3));
        }
    }
    let mut legend = chart.configure_series_labels();
    style_legend(&mut legend, SeriesLabelPosition::LowerRight);
    legend.draw()?;
    root.present()?;
    Ok(())
}

/// `success_vs_scale.png`: share of Monte Carlo draws kept in control per scale bin.
pub fn success_vs_scale(path: &Path, result: &SweepResult, max_scale: f64) -> PlotResult {
    let root = canvas(path, (1000, 500))?;
    let width = 0.25;
    let bins = (max_scale / width).ceil() as usize;
    let mut chart = builder(
        &root,
        "Monte Carlo draws in control, by disturbance scale",
        22,
    )
    .build_cartesian_2d(0.0..max_scale, 0.0..105.0)?;
    let mut mesh = chart.configure_mesh();
    style_mesh(
        &mut mesh,
        "disturbance scale (bins of 0.25)",
        "in control [%]",
    );
    mesh.draw()?;
    for c in ControllerKind::BOTH {
        let points: Vec<(f64, f64)> = (0..bins)
            .filter_map(|b| {
                let (lo, hi) = (b as f64 * width, (b + 1) as f64 * width);
                let in_bin: Vec<_> = result
                    .runs
                    .iter()
                    .filter(|r| r.perturbation.scale >= lo && r.perturbation.scale < hi)
                    .collect();
                if in_bin.is_empty() {
                    return None;
                }
                let ok = in_bin
                    .iter()
                    .filter(|r| r.outcomes[slot(c)].in_control)
                    .count();
                Some((0.5 * (lo + hi), 100.0 * ok as f64 / in_bin.len() as f64))
            })
            .collect();
        let col = color(c);
        chart
            .draw_series(LineSeries::new(points.clone(), col.stroke_width(3)))?
            .label(c.label())
            .legend(line_legend(col, 3));
        chart.draw_series(points.into_iter().map(|p| Circle::new(p, 4, col.filled())))?;
    }
    let mut legend = chart.configure_series_labels();
    style_legend(&mut legend, SeriesLabelPosition::LowerLeft);
    legend.draw()?;
    root.present()?;
    Ok(())
}

/// `survival_vs_scale.png`: share of the Monte Carlo draws in control per scale bin (solid,
/// dots at the bin centres), the nominal-plant grid in control (dashed, 100 % or 0 % per
/// grid point, the rotor-model half), and a vertical line at the scale where each torque
/// pulse of `base` exceeds the rotors' torque authority at hover thrust.
pub fn survival_vs_scale(
    path: &Path,
    base: &Scenario,
    result: &SweepResult,
    max_scale: f64,
) -> PlotResult {
    let root = canvas(path, (1000, 560))?;
    let mut chart = builder(
        &root,
        "In control vs disturbance scale, and the rotors' torque authority",
        22,
    )
    .build_cartesian_2d(0.0..max_scale, 0.0..110.0)?;
    let mut mesh = chart.configure_mesh();
    style_mesh(
        &mut mesh,
        "disturbance scale (× Table II)",
        "in control [%]",
    );
    mesh.draw()?;
    let bins = survival_bins(result, max_scale);
    for c in ControllerKind::BOTH {
        let col = color(c);
        let points: Vec<(f64, f64)> = bins
            .iter()
            .filter(|b| b.draws > 0)
            .map(|b| {
                let ok = b.in_control[slot(c)] as f64;
                (0.5 * (b.range.0 + b.range.1), 100.0 * ok / b.draws as f64)
            })
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), col.stroke_width(3)))?
            .label(format!("{} Monte Carlo draws", c.label()))
            .legend(line_legend(col, 3));
        chart.draw_series(points.into_iter().map(|p| Circle::new(p, 4, col.filled())))?;
        let mut grid: Vec<(f64, f64)> = result
            .grid
            .iter()
            .filter(|g| g.actuator)
            .map(|g| {
                let ok = g.outcomes[slot(c)].in_control;
                (g.scale, if ok { 100.0 } else { 0.0 })
            })
            .collect();
        grid.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Offset by a pixel's worth so the two controllers' grid lines stay apart.
        let lift = if c == ControllerKind::Smc { 1.5 } else { -1.5 };
        let grid: Vec<(f64, f64)> = grid.into_iter().map(|(x, y)| (x, y + lift)).collect();
        chart
            .draw_series(DashedLineSeries::new(grid, 9, 6, col.stroke_width(2)))?
            .label(format!("{} nominal plant (grid)", c.label()))
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (8, 0)], col.stroke_width(2))
                    + PathElement::new(vec![(13, 0), (21, 0)], col.stroke_width(2))
            });
    }
    let marker = RGBColor(90, 90, 90);
    for (i, x) in authority_crossings(base).iter().enumerate() {
        if !(x.scale.is_finite() && x.scale <= max_scale) {
            continue;
        }
        chart.draw_series(DashedLineSeries::new(
            [(x.scale, 0.0), (x.scale, 110.0)],
            5,
            4,
            marker.stroke_width(2),
        ))?;
        // Left of the line, near the top, right-aligned.
        let text = format!("{} > τ_max from {:.2}", channel_name(x.channel), x.scale);
        let style = (FONT, 15)
            .into_font()
            .color(&marker)
            .pos(Pos::new(HPos::Right, VPos::Top));
        chart.draw_series(std::iter::once(Text::new(
            text,
            (x.scale - 0.01 * max_scale, 108.0 - 7.0 * i as f64),
            style,
        )))?;
    }
    let mut legend = chart.configure_series_labels();
    style_legend(&mut legend, SeriesLabelPosition::LowerLeft);
    legend.draw()?;
    root.present()?;
    Ok(())
}

/// `long_flight_gains.png`: â₀ of roll and pitch over the flight for both laws (top), and
/// the position error (bottom, 10 s maxima).
pub fn long_flight_gains(path: &Path, flights: &[LongFlight]) -> PlotResult {
    let root = canvas(path, (1000, 800))?;
    let (top, bottom) = root.split_vertically(450);
    let hours = |t: f64| t / 3600.0;
    let t_max = flights
        .iter()
        .map(|f| hours(f.end_time))
        .fold(1e-6, f64::max);
    let a_max = flights
        .iter()
        .flat_map(|f| f.samples.iter())
        .map(|s| s.a0[0].max(s.a0[1]))
        .fold(1e-6, f64::max);
    let law_color = |law: Law| match law {
        Law::Plain => RGBColor(214, 39, 40),
        Law::Safeguarded => RGBColor(44, 160, 44),
    };
    let mut chart = builder(&top, "Adaptive estimate â₀ (roll solid, pitch dashed)", 22)
        .build_cartesian_2d(0.0..t_max, 0.0..a_max * 1.05)?;
    let mut mesh = chart.configure_mesh();
    style_mesh(&mut mesh, "time [h]", "â₀ [rad/s²]");
    mesh.draw()?;
    for f in flights {
        let col = law_color(f.law);
        let roll: Vec<(f64, f64)> = f.samples.iter().map(|s| (hours(s.time), s.a0[0])).collect();
        let pitch: Vec<(f64, f64)> = f.samples.iter().map(|s| (hours(s.time), s.a0[1])).collect();
        chart
            .draw_series(LineSeries::new(roll, col.stroke_width(2)))?
            .label(format!("{} law", f.law.id()))
            .legend(line_legend(col, 2));
        chart.draw_series(DashedLineSeries::new(pitch, 8, 5, col.stroke_width(2)))?;
    }
    let mut legend = chart.configure_series_labels();
    style_legend(&mut legend, SeriesLabelPosition::UpperLeft);
    legend.draw()?;

    let e_max = flights
        .iter()
        .flat_map(|f| f.samples.iter())
        .map(|s| s.position_error)
        .filter(|e| e.is_finite())
        .fold(1e-6, f64::max);
    let mut chart = builder(&bottom, "Position error ‖p − pʳ‖ (maximum per 10 s)", 20)
        .build_cartesian_2d(0.0..t_max, 0.0..e_max * 1.05)?;
    let mut mesh = chart.configure_mesh();
    style_mesh(&mut mesh, "time [h]", "error [m]");
    mesh.draw()?;
    for f in flights {
        let col = law_color(f.law);
        let maxima: Vec<(f64, f64)> = f
            .samples
            .chunks(10)
            .filter_map(|c| {
                let t = c.first()?.time;
                let m = c.iter().map(|s| s.position_error).fold(0.0, f64::max);
                Some((hours(t), m))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(maxima, col.stroke_width(2)))?
            .label(format!("{} law", f.law.id()))
            .legend(line_legend(col, 2));
    }
    let mut legend = chart.configure_series_labels();
    style_legend(&mut legend, SeriesLabelPosition::UpperLeft);
    legend.draw()?;
    root.present()?;
    Ok(())
}

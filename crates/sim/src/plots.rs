//! PNG figures equivalent to the paper's Fig. 1–4, drawn with `plotters`.
//!
//! The canvas, font, colours and axis and legend styles are the shared ones of `chart`.
//!
//! - `fig1_position.png`: (a) 3-D trajectory, (b) x/y/z responses, (c) x/y/z errors,
//!   (d) position error norm, eq. (34);
//! - `fig2_attitude.png`: roll and pitch against their references, and their errors;
//! - `fig3_torque.png`: roll and pitch torque commands and the effort ‖[τ_φ τ_θ]‖;
//! - `fig4_adaptive.png`: effective switching gains K_eff and sliding surfaces s, roll and
//!   pitch;
//! - `fig5_disturbance.png` (only when the scenario's offset-free estimator is on): the
//!   estimate d̂ against the true disturbance d = p̈ − a_f ([`Sample::true_disturbance`]),
//!   per axis, and the `[[wind]]` force over the plant's mass when there is wind.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::chart::{
    FONT, PlotResult, REFERENCE, builder, canvas, color, ensure_font, line_legend, style_legend,
    style_mesh,
};
#[cfg(test)]
use crate::run::ControllerKind;
use crate::run::{RunResult, Sample};
use crate::scenario::Scenario;

/// One curve of a panel.
struct Curve {
    label: String,
    color: RGBColor,
    dashed: bool,
    points: Vec<(f64, f64)>,
}

fn range(curves: &[Curve], pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    span(curves.iter().flat_map(|c| c.points.iter().map(&pick)))
}

/// Finite min..max of `values`, padded by 5 % (or by a fixed amount when flat).
fn span(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    if hi - lo < 1e-9 {
        let pad = if lo.abs() > 1e-9 { lo.abs() * 0.1 } else { 1.0 };
        return (lo - pad, hi + pad);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    curves: &[Curve],
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = range(curves, |p| p.0);
    let (y0, y1) = range(curves, |p| p.1);
    let mut chart = builder(area, title, 22).build_cartesian_2d(x0..x1, y0..y1)?;
    let y_digits = tick_digits(y1 - y0);
    let x_digits = tick_digits(x1 - x0);
    let (x_fmt, y_fmt) = (
        |v: &f64| tick_label(*v, x_digits),
        |v: &f64| tick_label(*v, y_digits),
    );
    let mut mesh = chart.configure_mesh();
    style_mesh(&mut mesh, x_label, y_label);
    mesh.x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .draw()?;
    for c in curves {
        let style = c.color.stroke_width(2);
        let anno = if c.dashed {
            chart.draw_series(DashedLineSeries::new(c.points.iter().copied(), 8, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(c.points.iter().copied(), style))?
        };
        anno.label(c.label.as_str()).legend(line_legend(c.color, 2));
    }
    let mut legend = chart.configure_series_labels();
    style_legend(&mut legend, legend_corner(curves, (x0, x1), (y0, y1)));
    legend.draw()?;
    Ok(())
}

/// Decimals for tick labels over a span (about three significant digits of the span).
fn tick_digits(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 1;
    }
    (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
}

/// A tick label without a "-0.0".
fn tick_label(v: f64, digits: usize) -> String {
    let text = format!("{v:.digits$}");
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

/// The corner of the panel that the curves cross least, for the legend.
fn legend_corner(curves: &[Curve], x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let corners = [
        (SeriesLabelPosition::UpperRight, true, true),
        (SeriesLabelPosition::UpperLeft, false, true),
        (SeriesLabelPosition::LowerRight, true, false),
        (SeriesLabelPosition::LowerLeft, false, false),
    ];
    let (w, h) = ((x.1 - x.0).max(1e-12), (y.1 - y.0).max(1e-12));
    let mut best = (usize::MAX, SeriesLabelPosition::UpperRight);
    for (pos, right, upper) in corners {
        let count = curves
            .iter()
            .flat_map(|c| c.points.iter())
            .filter(|p| {
                let (u, v) = ((p.0 - x.0) / w, (p.1 - y.0) / h);
                let in_x = if right { u > 0.65 } else { u < 0.35 };
                let in_y = if upper { v > 0.7 } else { v < 0.3 };
                in_x && in_y
            })
            .count();
        if count < best.0 {
            best = (count, pos);
        }
    }
    best.1
}

fn series(run: &RunResult, f: impl Fn(&Sample) -> f64) -> Vec<(f64, f64)> {
    run.samples.iter().map(|s| (s.time, f(s))).collect()
}

fn run_curves(runs: &[RunResult], f: impl Fn(&Sample) -> f64 + Copy) -> Vec<Curve> {
    runs.iter()
        .map(|r| Curve {
            label: r.controller.label().to_string(),
            color: color(r.controller),
            dashed: false,
            points: series(r, f),
        })
        .collect()
}

fn reference_curve(runs: &[RunResult], f: impl Fn(&Sample) -> f64) -> Option<Curve> {
    runs.first().map(|r| Curve {
        label: "reference".into(),
        color: REFERENCE,
        dashed: true,
        points: series(r, f),
    })
}

/// Figure file names and captions, in order.
pub const FIGURES: [(&str, &str); 4] = [
    (
        "fig1_position.png",
        "Fig. 1: outer-loop tracking: (a) 3-D trajectory, (b) position responses, (c) position \
         errors, (d) position error norm",
    ),
    (
        "fig2_attitude.png",
        "Fig. 2: inner-loop attitude tracking: roll and pitch against φ_d, θ_d, and their errors",
    ),
    (
        "fig3_torque.png",
        "Fig. 3: torque commands τ_φ, τ_θ and the roll–pitch effort ‖[τ_φ τ_θ]‖",
    ),
    (
        "fig4_adaptive.png",
        "Fig. 4: effective switching gains K_eff = K_2 + γ̂ and sliding surfaces s, roll and pitch",
    ),
];

/// The figure drawn when the estimator is on: file name and caption.
pub const DISTURBANCE_FIGURE: (&str, &str) = (
    "fig5_disturbance.png",
    "Fig. 5: disturbance estimate d̂ of the offset-free estimator (solid) against the true \
     disturbance d = p̈ − a_f (dashed), per axis",
);

const AXES: [&str; 3] = ["x", "y", "z"];

fn fig1(path: &Path, runs: &[RunResult]) -> PlotResult {
    let root = canvas(path, (1800, 1500))?;
    let rows = root.split_evenly((3, 1));
    let top = rows[0].split_evenly((1, 2));

    // (a) 3-D trajectory. plotters' 3-D y axis is vertical, so altitude z goes there.
    {
        let mut curves3 = Vec::new();
        if let Some(r) = runs.first() {
            curves3.push((
                "reference".to_string(),
                REFERENCE,
                r.samples
                    .iter()
                    .map(|s| (s.position_ref[0], s.position_ref[2], s.position_ref[1]))
                    .collect::<Vec<_>>(),
            ));
        }
        for r in runs {
            curves3.push((
                r.controller.label().to_string(),
                color(r.controller),
                r.samples
                    .iter()
                    .map(|s| (s.position[0], s.position[2], s.position[1]))
                    .collect(),
            ));
        }
        let all = || curves3.iter().flat_map(|(_, _, p)| p.iter());
        let (x0, x1) = span(all().map(|q| q.0));
        let (z0, z1) = span(all().map(|q| q.1));
        let (y0, y1) = span(all().map(|q| q.2));
        let mut chart = ChartBuilder::on(&top[0])
            .caption("(a) 3-D trajectory", (FONT, 22))
            .margin(12)
            .build_cartesian_3d(x0..x1, z0..z1, y0..y1)?;
        chart.with_projection(|mut p| {
            p.pitch = 0.5;
            p.yaw = 0.6;
            p.scale = 0.85;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .label_style((FONT, 14))
            .light_grid_style(RGBColor(225, 225, 225))
            .max_light_lines(3)
            .draw()?;
        for (label, c, pts) in &curves3 {
            let c = *c;
            let anno =
                chart.draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?;
            anno.label(label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FONT, 15))
            .draw()?;
        top[0].draw(&Text::new(
            "horizontal: x, y [m]; vertical: z [m]",
            (20, top[0].dim_in_pixel().1 as i32 - 24),
            (FONT, 15),
        ))?;
    }

    // (d) error norm.
    panel(
        &top[1],
        "(d) position error norm ‖p − p_d‖",
        "t [s]",
        "e_p [m]",
        &run_curves(runs, |s| {
            (0..3)
                .map(|i| (s.position[i] - s.position_ref[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        }),
    )?;

    // (b) responses and (c) errors per axis.
    let responses = rows[1].split_evenly((1, 3));
    let errors = rows[2].split_evenly((1, 3));
    for axis in 0..3 {
        let mut curves = run_curves(runs, |s| s.position[axis]);
        if let Some(r) = reference_curve(runs, |s| s.position_ref[axis]) {
            curves.insert(0, r);
        }
        panel(
            &responses[axis],
            &format!("(b) {} position", AXES[axis]),
            "t [s]",
            &format!("{} [m]", AXES[axis]),
            &curves,
        )?;
        panel(
            &errors[axis],
            &format!("(c) {} error", AXES[axis]),
            "t [s]",
            &format!("{0} − {0}_d [m]", AXES[axis]),
            &run_curves(runs, |s| s.position[axis] - s.position_ref[axis]),
        )?;
    }
    root.present()?;
    Ok(())
}

fn attitude_curves(runs: &[RunResult], axis: usize) -> Vec<Curve> {
    let mut curves = Vec::new();
    for r in runs {
        curves.push(Curve {
            label: format!("{} reference", r.controller.label()),
            color: color(r.controller).mix(0.6).to_rgba().into_rgb(),
            dashed: true,
            points: series(r, |s| s.control.attitude_ref[axis].to_degrees()),
        });
        curves.push(Curve {
            label: r.controller.label().to_string(),
            color: color(r.controller),
            dashed: false,
            points: series(r, |s| s.attitude[axis].to_degrees()),
        });
    }
    curves
}

trait IntoRgb {
    fn into_rgb(self) -> RGBColor;
}

impl IntoRgb for RGBAColor {
    fn into_rgb(self) -> RGBColor {
        // Blend with white by the alpha, as it would appear on the white background.
        let RGBAColor(r, g, b, a) = self;
        let mix = |c: u8| {
            (f64::from(c) * a + 255.0 * (1.0 - a))
                .round()
                .clamp(0.0, 255.0) as u8
        };
        RGBColor(mix(r), mix(g), mix(b))
    }
}

fn fig2(path: &Path, runs: &[RunResult]) -> PlotResult {
    let root = canvas(path, (1600, 1100))?;
    let p = root.split_evenly((2, 2));
    panel(
        &p[0],
        "(a) roll tracking",
        "t [s]",
        "φ [deg]",
        &attitude_curves(runs, 0),
    )?;
    panel(
        &p[1],
        "(b) pitch tracking",
        "t [s]",
        "θ [deg]",
        &attitude_curves(runs, 1),
    )?;
    panel(
        &p[2],
        "(c) roll error",
        "t [s]",
        "φ − φ_d [deg]",
        &run_curves(runs, |s| {
            (s.attitude[0] - s.control.attitude_ref[0]).to_degrees()
        }),
    )?;
    panel(
        &p[3],
        "(d) pitch error",
        "t [s]",
        "θ − θ_d [deg]",
        &run_curves(runs, |s| {
            (s.attitude[1] - s.control.attitude_ref[1]).to_degrees()
        }),
    )?;
    root.present()?;
    Ok(())
}

fn fig3(path: &Path, runs: &[RunResult]) -> PlotResult {
    let root = canvas(path, (1600, 1300))?;
    let p = root.split_evenly((3, 1));
    panel(
        &p[0],
        "(a) roll torque command",
        "t [s]",
        "τ_φ [N m]",
        &run_curves(runs, |s| s.control.gf[1]),
    )?;
    panel(
        &p[1],
        "(b) pitch torque command",
        "t [s]",
        "τ_θ [N m]",
        &run_curves(runs, |s| s.control.gf[2]),
    )?;
    panel(
        &p[2],
        "(c) roll–pitch torque effort",
        "t [s]",
        "‖[τ_φ τ_θ]‖ [N m]",
        &run_curves(runs, |s| s.control.gf[1].hypot(s.control.gf[2])),
    )?;
    root.present()?;
    Ok(())
}

fn fig4(path: &Path, runs: &[RunResult]) -> PlotResult {
    let root = canvas(path, (1600, 1100))?;
    let p = root.split_evenly((2, 2));
    panel(
        &p[0],
        "(a) effective gain, roll",
        "t [s]",
        "K_eff,φ [rad/s²]",
        &run_curves(runs, |s| s.control.switching_gain[0]),
    )?;
    panel(
        &p[1],
        "(b) effective gain, pitch",
        "t [s]",
        "K_eff,θ [rad/s²]",
        &run_curves(runs, |s| s.control.switching_gain[1]),
    )?;
    panel(
        &p[2],
        "(c) sliding surface, roll",
        "t [s]",
        "s_φ [rad/s]",
        &run_curves(runs, |s| s.control.sliding_surface[0]),
    )?;
    panel(
        &p[3],
        "(d) sliding surface, pitch",
        "t [s]",
        "s_θ [rad/s]",
        &run_curves(runs, |s| s.control.sliding_surface[1]),
    )?;
    root.present()?;
    Ok(())
}

fn fig5(path: &Path, scenario: &Scenario, runs: &[RunResult]) -> PlotResult {
    let root = canvas(path, (1600, 1300))?;
    let p = root.split_evenly((3, 1));
    let mass = scenario.plant_vehicle().mass;
    for (axis, area) in p.iter().enumerate() {
        let mut curves = Vec::new();
        // The wind's own share of d, F/m on the plant's mass, where the scenario has wind.
        if !scenario.wind.is_empty()
            && let Some(r) = runs.first()
        {
            curves.push(Curve {
                label: "wind F/m".into(),
                color: REFERENCE,
                dashed: false,
                points: series(r, |s| s.wind[axis] / mass),
            });
        }
        for r in runs {
            curves.push(Curve {
                label: format!("{} true d", r.controller.label()),
                color: color(r.controller).mix(0.55).to_rgba().into_rgb(),
                dashed: true,
                points: series(r, |s| s.true_disturbance()[axis]),
            });
            curves.push(Curve {
                label: format!("{} estimate d̂", r.controller.label()),
                color: color(r.controller),
                dashed: false,
                points: series(r, |s| s.control.disturbance_estimate[axis]),
            });
        }
        panel(
            area,
            &format!("({}) {} disturbance", ["a", "b", "c"][axis], AXES[axis]),
            "t [s]",
            &format!("d_{} [m/s²]", AXES[axis]),
            &curves,
        )?;
    }
    root.present()?;
    Ok(())
}

/// Draws the four figures into `dir`, and [`DISTURBANCE_FIGURE`] when `scenario`'s
/// estimator is on; returns their file names and captions.
pub fn write_figures(
    dir: &Path,
    scenario: &Scenario,
    runs: &[RunResult],
) -> PlotResult<Vec<(String, String)>> {
    ensure_font()?;
    std::fs::create_dir_all(dir)?;
    let draw: [fn(&Path, &[RunResult]) -> PlotResult; 4] = [fig1, fig2, fig3, fig4];
    let mut out = Vec::new();
    for ((name, caption), f) in FIGURES.iter().zip(draw) {
        f(&dir.join(name), runs)?;
        out.push((name.to_string(), caption.to_string()));
    }
    if scenario.estimator.enabled {
        let (name, caption) = DISTURBANCE_FIGURE;
        fig5(&dir.join(name), scenario, runs)?;
        out.push((name.to_string(), caption.to_string()));
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::field_reassign_with_default)]
mod tests {
    use super::*;
    use crate::run::simulate;
    use crate::run::tests::pd_law;
    use crate::scenario::Scenario;

    #[test]
    fn draws_four_pngs() {
        // A shortened paper scenario (12 s, pulses at 3, 5 and 7 s) keeps the test quick.
        let mut s = Scenario::default();
        s.duration = 12.0;
        s.reference.start_time = 2.0;
        s.reference.duration = 8.0;
        for (pulse, onset) in s.disturbances.iter_mut().zip([3.0, 5.0, 7.0]) {
            pulse.onset = onset;
        }
        let runs: Vec<RunResult> = ControllerKind::BOTH
            .iter()
            .map(|&k| {
                let mut sk = s.clone();
                // Make the two curves differ visibly.
                if k == ControllerKind::Smc {
                    sk.disturbances.iter_mut().for_each(|d| d.amplitude *= 1.5);
                }
                simulate(&sk, k, pd_law(&sk)).unwrap()
            })
            .collect();
        // Set KESTREL_SIM_FIGURE_DIR to keep the figures for a look.
        let keep = std::env::var_os("KESTREL_SIM_FIGURE_DIR");
        let dir = keep.clone().map_or_else(
            || std::env::temp_dir().join(format!("kestrel-sim-figs-{}", std::process::id())),
            std::path::PathBuf::from,
        );
        let written = write_figures(&dir, &s, &runs).unwrap();
        assert_eq!(written.len(), 4);
        for (name, _) in &written {
            let bytes = std::fs::read(dir.join(name)).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}");
            assert!(bytes.len() > 20_000, "{name} is suspiciously small");
        }
        assert!(!dir.join(DISTURBANCE_FIGURE.0).exists());
        // With the estimator on, the disturbance figure is drawn as well (here with the
        // wind curve of a scenario that has wind).
        s.estimator.enabled = true;
        s.wind = vec![crate::scenario::ConstantForce {
            force: [1.0, 0.0, 0.0],
            onset: 1.0,
            ramp: 0.0,
            end: None,
        }];
        let written = write_figures(&dir, &s, &runs).unwrap();
        assert_eq!(written.len(), 5);
        assert_eq!(written[4].0, DISTURBANCE_FIGURE.0);
        let bytes = std::fs::read(dir.join(DISTURBANCE_FIGURE.0)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert!(bytes.len() > 20_000, "fig5 is suspiciously small");
        if keep.is_none() {
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
}

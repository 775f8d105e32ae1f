//! PNG plots (plotters): the reference trajectory and training curves.

use anyhow::{Context, Result};
use image::ImageEncoder;
use kick_engine::joints::LEG_JOINTS;
use kick_engine::reference::ReferenceTrajectory;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Fonts are looked up at run time (plotters' pure-Rust text needs one registered); without a
/// font the plots are still drawn, only without labels.
fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        let candidates = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ];
        for c in candidates {
            if let Ok(bytes) = std::fs::read(c) {
                let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, leaked).is_ok() {
                    return true;
                }
            }
        }
        tracing::warn!("no TrueType font found; plots are drawn without labels");
        false
    })
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    C[i % C.len()]
}

/// A line chart with named series and optional vertical markers; `series` are (name, points).
fn chart(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>, bool)],
    markers: &[(f64, &str)],
) -> Result<()> {
    let labels = font_available();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (_, pts, _) in series {
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 >= x1 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(10)
        .x_label_area_size(if labels { 35 } else { 5 })
        .y_label_area_size(if labels { 55 } else { 5 });
    if labels {
        builder.caption(title, ("sans-serif", 18));
    }
    let mut c = builder.build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))?;
    let mut mesh = c.configure_mesh();
    if labels {
        mesh.x_desc(x_label).y_desc(y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw()?;
    for (i, (name, pts, dashed)) in series.iter().enumerate() {
        let color = palette(i);
        let style = if *dashed {
            color.stroke_width(1)
        } else {
            color.stroke_width(2)
        };
        let s = c.draw_series(LineSeries::new(pts.iter().copied(), style))?;
        if labels {
            s.label(name.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 15, y)], color.stroke_width(2))
            });
        }
    }
    for &(t, name) in markers {
        c.draw_series(LineSeries::new(
            vec![(t, y0 - pad), (t, y1 + pad)],
            BLACK.mix(0.3),
        ))?;
        if labels && !name.is_empty() {
            c.draw_series(std::iter::once(Text::new(
                name.to_string(),
                (t, y1 + pad * 0.5),
                ("sans-serif", 11),
            )))?;
        }
    }
    if labels {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    Ok(())
}

/// Encode an RGB buffer as PNG.
fn encode_png(buf: &[u8], w: u32, h: u32) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(buf, w, h, image::ColorType::Rgb8)
        .context("encoding PNG")?;
    Ok(out)
}

/// The reference plot as PNG bytes: both legs' joint angles and the trunk / sole positions, phases marked.
pub fn reference_png(t: &ReferenceTrajectory) -> Result<Vec<u8>> {
    let (w, h) = (1400u32, 1000u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((2, 2));
        let abbrev = [
            "HipYaw",
            "HipRoll",
            "HipPitch",
            "Knee",
            "AnklePitch",
            "AnkleRoll",
        ];
        // Each phase is labelled at its start.
        let names = [
            "trunk",
            "raise",
            "windup",
            "kick",
            "back",
            "lower",
            "trunk back",
            "",
        ];
        let mut markers: Vec<(f64, &str)> = vec![(0.0, names[0])];
        for (i, &end) in t.meta.phase_ends.iter().enumerate() {
            markers.push((end, names[i + 1]));
        }
        for (a, leg) in [(0usize, "left"), (6, "right")] {
            let series: Vec<(String, Vec<(f64, f64)>, bool)> = (0..6)
                .map(|j| {
                    (
                        abbrev[j].to_string(),
                        t.time
                            .iter()
                            .zip(&t.joint_pos)
                            .map(|(&x, q)| (x, q[a + j]))
                            .collect(),
                        false,
                    )
                })
                .collect();
            let area = if a == 0 { &areas[0] } else { &areas[1] };
            chart(
                area,
                &format!("{leg} leg joints ({}..)", LEG_JOINTS[a]),
                "time [s]",
                "angle [rad]",
                &series,
                &markers,
            )?;
        }
        let axis = |i: usize, f: &dyn Fn(usize) -> nalgebra::Vector3<f64>| -> Vec<(f64, f64)> {
            (0..t.len()).map(|k| (t.time[k], f(k)[i])).collect()
        };
        let mut pos = Vec::new();
        for (name, get) in [
            (
                "trunk",
                &(|k: usize| t.trunk[k].translation.vector)
                    as &dyn Fn(usize) -> nalgebra::Vector3<f64>,
            ),
            ("left sole", &|k: usize| t.left_sole[k].translation.vector),
            ("right sole", &|k: usize| t.right_sole[k].translation.vector),
        ] {
            for (i, c) in ["x", "y", "z"].iter().enumerate() {
                if i < 2 {
                    pos.push((format!("{name} {c}"), axis(i, get), name == "trunk"));
                }
            }
        }
        chart(
            &areas[2],
            "horizontal positions (support-sole frame)",
            "time [s]",
            "position [m]",
            &pos,
            &markers,
        )?;
        let z: Vec<(String, Vec<(f64, f64)>, bool)> = vec![
            (
                "trunk z".into(),
                axis(2, &|k| t.trunk[k].translation.vector),
                false,
            ),
            (
                "left sole z".into(),
                axis(2, &|k| t.left_sole[k].translation.vector),
                false,
            ),
            (
                "right sole z".into(),
                axis(2, &|k| t.right_sole[k].translation.vector),
                false,
            ),
        ];
        chart(&areas[3], "heights", "time [s]", "z [m]", &z, &markers)?;
        root.present().context("drawing the plot")?;
    }
    encode_png(&buf, w, h)
}

/// A simple line plot of training curves: (name, [(step, value)]).
pub fn curves_png(
    title: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    path: &Path,
) -> Result<()> {
    let (w, h) = (1000u32, 600u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let s: Vec<(String, Vec<(f64, f64)>, bool)> = series
            .iter()
            .map(|(n, p)| (n.clone(), p.clone(), false))
            .collect();
        chart(&root, title, "environment steps", y_label, &s, &[])?;
        root.present()?;
    }
    kick_engine::atomic::write_atomic(path, &encode_png(&buf, w, h)?)?;
    Ok(())
}

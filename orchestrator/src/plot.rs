//! PNG plots (plotters): the reference trajectory and training curves.

use anyhow::{Context, Result};
use image::ImageEncoder;
use kick_engine::joints::LEG_JOINTS;
use kick_engine::reference::ReferenceTrajectory;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Fonts are looked up at run time (plotters' pure-Rust text needs one registered); without a
/// font the plots are still drawn, only without labels. Headless GPU hosts often have no system
/// fonts, so the fonts that the pinned `mujoco` wheel ships are tried too.
fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        for c in font_candidates(&FontSearch::from_env()) {
            if let Ok(bytes) = std::fs::read(&c) {
                let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, leaked).is_ok() {
                    tracing::debug!("plot labels use {}", c.display());
                    return true;
                }
            }
        }
        tracing::warn!(
            "no TrueType font found (set DEEPKICK_FONT=/path/to/font.ttf); plots are drawn without labels"
        );
        false
    })
}

/// Where fonts are looked for; `from_env` reads the process environment.
#[derive(Debug, Default, Clone)]
struct FontSearch {
    /// `$DEEPKICK_FONT`: a font file the user chose.
    explicit: Option<PathBuf>,
    /// Folders searched (a few levels deep) for `.ttf` files: the system's font folders.
    font_dirs: Vec<PathBuf>,
    /// Python environments / site-packages folders whose `mujoco` package may ship fonts.
    python_dirs: Vec<PathBuf>,
}

impl FontSearch {
    fn from_env() -> Self {
        let var = |k: &str| {
            std::env::var_os(k)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
        };
        let mut font_dirs: Vec<PathBuf> = ["/usr/share/fonts", "/usr/local/share/fonts"]
            .iter()
            .map(PathBuf::from)
            .collect();
        if let Some(home) = var("HOME") {
            font_dirs.push(home.join(".fonts"));
            font_dirs.push(home.join(".local/share/fonts"));
        }
        let mut python_dirs = Vec::new();
        python_dirs.extend(var("VIRTUAL_ENV"));
        if let Some(root) = var("DEEPKICK_ROOT") {
            python_dirs.push(root.join(".venv"));
        }
        python_dirs.push(PathBuf::from(".venv"));
        if let Some(pp) = std::env::var_os("PYTHONPATH") {
            python_dirs.extend(std::env::split_paths(&pp));
        }
        FontSearch {
            explicit: var("DEEPKICK_FONT"),
            font_dirs,
            python_dirs,
        }
    }
}

/// Font files to try, best first: the user's, DejaVu / Liberation Sans, any other system `.ttf`,
/// then the fonts inside the Python environment's `mujoco` package.
fn font_candidates(search: &FontSearch) -> Vec<PathBuf> {
    fn ttf_files(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() && depth > 0 {
                ttf_files(&p, depth - 1, out);
            } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ttf")) {
                out.push(p);
            }
        }
    }
    let mut out: Vec<PathBuf> = search.explicit.iter().cloned().collect();
    let mut system = Vec::new();
    for d in &search.font_dirs {
        ttf_files(d, 4, &mut system);
    }
    let rank = |p: &PathBuf| {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        if name == "dejavusans.ttf" {
            0
        } else if name == "liberationsans-regular.ttf" {
            1
        } else if name.contains("sans") && !name.contains("bold") && !name.contains("italic") {
            2
        } else {
            3
        }
    };
    system.sort_by_key(rank);
    out.extend(system);
    for d in &search.python_dirs {
        // A venv (lib/python3.X/site-packages) or a site-packages folder itself.
        let mut site = vec![d.clone()];
        if let Ok(libs) = std::fs::read_dir(d.join("lib")) {
            let mut libs: Vec<_> = libs
                .flatten()
                .map(|e| e.path().join("site-packages"))
                .collect();
            libs.sort();
            site.extend(libs);
        }
        for sp in site {
            let mut fonts = Vec::new();
            ttf_files(&sp.join("mujoco/experimental/studio/assets"), 0, &mut fonts);
            // The static (non-variable) regular face first.
            fonts.sort_by_key(|p| !p.to_string_lossy().contains("Mono-Regular"));
            out.extend(
                fonts
                    .into_iter()
                    .filter(|p| !p.to_string_lossy().contains("fontawesome")),
            );
        }
    }
    out
}

fn palette(i: usize) -> RGBColor {
    // Ten distinct colours: the nine observation states of a results figure each get their own.
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// Axis numbers like "2.5M" / "120k" (environment steps run into the millions).
fn human(v: f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        format!("{:.1}M", v / 1e6)
    } else if a >= 1e4 {
        format!("{:.0}k", v / 1e3)
    } else if a >= 100.0 || v == v.round() {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

/// How a panel's axes look: the caption's font size, the margin and the x labels' area [px].
struct Frame<'s> {
    title: &'s str,
    caption_size: u32,
    margin: u32,
    x_label_area: u32,
    x_desc: &'s str,
    y_desc: &'s str,
}

type Axes<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A panel's axes over `x` and `y`, with the caption, the axis names and their numbers only where a
/// font is there (`font_available`); `x_numbers` formats the x axis's numbers.
fn framed_axes<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    f: &Frame,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    x_numbers: Option<&dyn Fn(&f64) -> String>,
) -> Result<Axes<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let labels = font_available();
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(f.margin)
        .x_label_area_size(if labels { f.x_label_area } else { 5 })
        .y_label_area_size(if labels { 55 } else { 5 });
    if labels {
        builder.caption(f.title, ("sans-serif", f.caption_size));
    }
    let mut c = builder.build_cartesian_2d(x, y)?;
    let mut mesh = c.configure_mesh();
    if labels {
        mesh.x_desc(f.x_desc).y_desc(f.y_desc);
        if let Some(fmt) = x_numbers {
            mesh.x_label_formatter(fmt);
        }
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw()?;
    Ok(c)
}

/// A line chart with named series (name, points, dashed), optional vertical markers and an optional
/// fixed y range (e.g. [0, 1] for a rate).
fn chart(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>, bool)],
    markers: &[(f64, &str)],
    y_range: Option<(f64, f64)>,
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
    if let Some((lo, hi)) = y_range {
        (y0, y1) = (lo, hi);
    }
    if x0 >= x1 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-3);
    let frame = Frame {
        title,
        caption_size: 18,
        margin: 10,
        x_label_area: 35,
        x_desc: x_label,
        y_desc: y_label,
    };
    let fmt = |v: &f64| human(*v);
    let mut c = framed_axes(area, &frame, x0..x1, (y0 - pad)..(y1 + pad), Some(&fmt))?;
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
    // A label that would run past the right edge ends at the edge instead (about 6.5 px per
    // character at size 11).
    let px_per_x = c.plotting_area().dim_in_pixel().0 as f64 / (x1 - x0);
    for &(t, name) in markers {
        c.draw_series(LineSeries::new(
            vec![(t, y0 - pad), (t, y1 + pad)],
            BLACK.mix(0.3),
        ))?;
        if labels && !name.is_empty() {
            let width = 6.5 * name.chars().count() as f64 / px_per_x;
            c.draw_series(std::iter::once(Text::new(
                name.to_string(),
                (t.min(x1 - width), y1 + pad * 0.5),
                ("sans-serif", 11),
            )))?;
        }
    }
    if labels {
        // Below the row of marker labels, so that it hides none of them.
        let below = if markers.is_empty() { 5 } else { 28 };
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::Coordinate(5, below))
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
                None,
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
            None,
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
        chart(
            &areas[3], "heights", "time [s]", "z [m]", &z, &markers, None,
        )?;
        root.present().context("drawing the plot")?;
    }
    encode_png(&buf, w, h)
}

/// A simple line plot of training curves: (name, [(step, value)]).
pub fn curves_png(
    title: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    reference: Option<(&str, f64)>,
    path: &Path,
) -> Result<()> {
    let (w, h) = (1000u32, 600u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut s: Vec<(String, Vec<(f64, f64)>, bool)> = series
            .iter()
            .map(|(n, p)| (n.clone(), p.clone(), false))
            .collect();
        // A horizontal dashed line across the curves' steps (e.g. the demonstration's value).
        let xs = series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0));
        let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
        if let (Some((name, y)), true) = (reference, x0 <= x1) {
            s.push(hline(name, x0, x1, y));
        }
        chart(&root, title, "environment steps", y_label, &s, &[], None)?;
        root.present()?;
    }
    kick_engine::atomic::write_atomic(path, &encode_png(&buf, w, h)?)?;
    Ok(())
}

fn hline(name: &str, x0: f64, x1: f64, y: f64) -> (String, Vec<(f64, f64)>, bool) {
    (name.to_string(), vec![(x0, y), (x1, y)], true)
}

/// learning.png: episode reward, final ball distance and fall rate of the evaluations against
/// environment steps (top row) and wall time (bottom row); `demo` = the demonstration's (ball
/// distance, fall rate, reward) as dashed lines.
pub fn learning_png(
    points: &[crate::curves::EvalPoint],
    demo: Option<(f64, f64, f64)>,
    path: &Path,
) -> Result<()> {
    let (w, h) = (1500u32, 800u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((2, 3));
        type Get = fn(&crate::curves::EvalPoint) -> Option<f64>;
        let metrics: [(&str, &str, Get, Option<f64>); 3] = [
            (
                "episode reward",
                "reward",
                |p| Some(p.reward),
                demo.map(|d| d.2),
            ),
            ("final ball distance", "m", |p| p.ball, demo.map(|d| d.0)),
            (
                "fall rate",
                "share of episodes",
                |p| p.fall,
                demo.map(|d| d.1),
            ),
        ];
        for (row, (x_label, x_of)) in [
            (
                "environment steps",
                (|p: &crate::curves::EvalPoint| p.step) as fn(&crate::curves::EvalPoint) -> f64,
            ),
            ("wall time [s]", |p: &crate::curves::EvalPoint| p.elapsed_s),
        ]
        .into_iter()
        .enumerate()
        {
            for (col, (title, unit, get, demo_v)) in metrics.iter().enumerate() {
                let pts: Vec<(f64, f64)> = points
                    .iter()
                    .filter_map(|p| get(p).map(|v| (x_of(p), v)))
                    .filter(|(x, _)| x.is_finite())
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let (x0, x1) = (pts[0].0, pts[pts.len() - 1].0.max(pts[0].0 + 1.0));
                let mut s = vec![("policy".to_string(), pts, false)];
                if let Some(d) = demo_v {
                    s.push(hline("demonstration", x0, x1, *d));
                }
                let range = (col == 2).then_some((0.0, 1.0));
                chart(&panels[row * 3 + col], title, x_label, unit, &s, &[], range)?;
            }
        }
        root.present()?;
    }
    kick_engine::atomic::write_atomic(path, &encode_png(&buf, w, h)?)?;
    Ok(())
}

type PointGet = fn(&crate::curves::EvalPoint) -> Option<f64>;

/// study.png: final ball distance and fall rate against environment steps, one line per variant.
pub fn study_png(curves: &[(String, Vec<crate::curves::EvalPoint>)], path: &Path) -> Result<()> {
    panels_png(
        curves,
        &[
            ("final ball distance", "m", |p| p.ball, None),
            (
                "fall rate",
                "share of episodes",
                |p| p.fall,
                Some((0.0, 1.0)),
            ),
        ],
        path,
    )
}

/// The results report's learning curves: one row of panels per group (the action space),
/// episode reward and standing ball distance (a fall counting 0) against environment steps, one line
/// per table row of the group.
pub fn rows_png(
    groups: &[(String, Vec<(String, Vec<crate::curves::EvalPoint>)>)],
    path: &Path,
) -> Result<()> {
    let (w, h) = (1400u32, 520 * groups.len().max(1) as u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((groups.len().max(1), 2));
        let metrics: [(&str, &str, PointGet); 2] = [
            ("episode reward", "reward", |p| Some(p.reward)),
            ("standing ball distance (a fall counts 0)", "m", |p| {
                p.standing
            }),
        ];
        for (g, (group, curves)) in groups.iter().enumerate() {
            for (i, (title, unit, get)) in metrics.iter().enumerate() {
                let s: Vec<(String, Vec<(f64, f64)>, bool)> = curves
                    .iter()
                    .map(|(n, pts)| {
                        let xy = pts.iter().filter_map(|p| get(p).map(|v| (p.step, v)));
                        (n.clone(), xy.collect::<Vec<_>>(), false)
                    })
                    .filter(|(_, p, _)| !p.is_empty())
                    .collect();
                if !s.is_empty() {
                    let t = format!("{group}: {title}");
                    chart(
                        &panels[2 * g + i],
                        &t,
                        "environment steps",
                        unit,
                        &s,
                        &[],
                        None,
                    )?;
                }
            }
        }
        root.present()?;
    }
    kick_engine::atomic::write_atomic(path, &encode_png(&buf, w, h)?)?;
    Ok(())
}

/// Panels side by side, one per metric (title, unit, value, fixed y range), one line per curve.
fn panels_png(
    curves: &[(String, Vec<crate::curves::EvalPoint>)],
    metrics: &[(&str, &str, PointGet, Option<(f64, f64)>)],
    path: &Path,
) -> Result<()> {
    let (w, h) = (1400u32, 600u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, metrics.len()));
        for (i, (title, unit, get, range)) in metrics.iter().enumerate() {
            let s: Vec<(String, Vec<(f64, f64)>, bool)> = curves
                .iter()
                .map(|(n, pts)| {
                    (
                        n.clone(),
                        pts.iter()
                            .filter_map(|p| get(p).map(|v| (p.step, v)))
                            .collect::<Vec<_>>(),
                        false,
                    )
                })
                .filter(|(_, p, _)| !p.is_empty())
                .collect();
            if !s.is_empty() {
                chart(
                    &panels[i],
                    title,
                    "environment steps",
                    unit,
                    &s,
                    &[],
                    *range,
                )?;
            }
        }
        root.present()?;
    }
    kick_engine::atomic::write_atomic(path, &encode_png(&buf, w, h)?)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"x").unwrap();
    }

    #[test]
    fn fonts_are_found_in_system_folders_and_in_the_mujoco_package() {
        let tmp = std::env::temp_dir().join(format!("deepkick-fonts-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        let sys = tmp.join("share/fonts");
        touch(&sys.join("truetype/noto/NotoSerif-Bold.ttf"));
        touch(&sys.join("truetype/dejavu/DejaVuSans.ttf"));
        touch(&sys.join("misc/readme.txt"));
        let venv = tmp.join("venv");
        let assets = venv.join("lib/python3.12/site-packages/mujoco/experimental/studio/assets");
        touch(&assets.join("AtkinsonHyperlegibleNext[wght].ttf"));
        touch(&assets.join("AtkinsonHyperlegibleMono-Regular.ttf"));
        touch(&assets.join("fontawesome-webfont.ttf"));
        let search = FontSearch {
            explicit: Some(tmp.join("mine.ttf")),
            font_dirs: vec![sys.clone(), tmp.join("does-not-exist")],
            python_dirs: vec![venv.clone()],
        };
        let names: Vec<String> = font_candidates(&search)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "mine.ttf",
                "DejaVuSans.ttf",
                "NotoSerif-Bold.ttf",
                "AtkinsonHyperlegibleMono-Regular.ttf",
                "AtkinsonHyperlegibleNext[wght].ttf"
            ]
        );
        // Nothing to find: no candidates (the plots are then drawn without labels).
        let empty = FontSearch {
            font_dirs: vec![tmp.join("none")],
            ..FontSearch::default()
        };
        assert!(font_candidates(&empty).is_empty());
        let _ = std::fs::remove_dir_all(&tmp);
    }

    #[test]
    fn the_font_of_the_pinned_mujoco_wheel_can_label_plots() {
        // scripts/test creates .venv before the Rust tests run; the wheel's font must parse.
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let venv = std::env::var_os("VIRTUAL_ENV")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join(".venv"));
        let search = FontSearch {
            python_dirs: vec![venv],
            ..FontSearch::default()
        };
        let font = font_candidates(&search)
            .into_iter()
            .next()
            .expect("the mujoco package in .venv ships fonts");
        let bytes: &'static [u8] = Box::leak(std::fs::read(&font).unwrap().into_boxed_slice());
        assert!(
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok(),
            "{} does not load",
            font.display()
        );
    }
}

/// One point of a tuning study's scatter plot.
#[derive(Debug, Clone, Copy)]
pub struct TrialPoint {
    /// Ball distance [m].
    pub ball: f64,
    /// Instability (below 1: no draw fell).
    pub instability: f64,
    /// Launch direction error [deg].
    pub direction_error: f64,
    /// On the Pareto front.
    pub front: bool,
}

/// front.png of `orchestrator tune-kick`: ball distance against instability and against direction
/// error, every finished trial in grey, the Pareto front in blue, the base parameters (red) and the
/// chosen kick (green) marked.
pub fn front_png(
    points: &[TrialPoint],
    base: Option<TrialPoint>,
    chosen: Option<TrialPoint>,
    path: &Path,
) -> Result<()> {
    let (w, h) = (1400u32, 600u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let labels = font_available();
        let panels = root.split_evenly((1, 2));
        type Axis = fn(&TrialPoint) -> f64;
        let axes: [(&str, &str, Axis); 2] = [
            (
                "ball distance against instability",
                "instability: falls + severity (< 1: no fall)",
                |p| p.instability,
            ),
            (
                "ball distance against direction error",
                "launch direction error [deg]",
                |p| p.direction_error.min(90.0),
            ),
        ];
        for (panel, (title, x_label, x_of)) in panels.iter().zip(axes) {
            let all = points.iter().chain(base.iter()).chain(chosen.iter());
            let (mut x1, mut y1) = (1e-3f64, 1e-3f64);
            for p in all {
                x1 = x1.max(x_of(p));
                y1 = y1.max(p.ball);
            }
            let frame = Frame {
                title,
                caption_size: 18,
                margin: 12,
                x_label_area: 40,
                x_desc: x_label,
                y_desc: "ball distance [m]",
            };
            let mut c = framed_axes(panel, &frame, 0.0..x1 * 1.05, 0.0..y1 * 1.08, None)?;
            let grey = RGBColor(170, 170, 170);
            c.draw_series(
                points
                    .iter()
                    .filter(|p| !p.front)
                    .map(|p| Circle::new((x_of(p), p.ball), 2, grey.filled())),
            )?;
            let s = c.draw_series(
                points
                    .iter()
                    .filter(|p| p.front)
                    .map(|p| Circle::new((x_of(p), p.ball), 4, BLUE.filled())),
            )?;
            if labels {
                s.label("Pareto front")
                    .legend(|(x, y)| Circle::new((x, y), 4, BLUE.filled()));
            }
            for (p, color, name) in [(base, RED, "base parameters"), (chosen, GREEN, "chosen")] {
                if let Some(p) = p {
                    let s = c.draw_series(std::iter::once(Circle::new(
                        (x_of(&p), p.ball),
                        7,
                        color.stroke_width(3),
                    )))?;
                    if labels {
                        s.label(name)
                            .legend(move |(x, y)| Circle::new((x, y), 5, color.stroke_width(2)));
                    }
                }
            }
            if labels {
                c.configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .position(SeriesLabelPosition::UpperRight)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }
        root.present()?;
    }
    kick_engine::atomic::write_atomic(path, &encode_png(&buf, w, h)?)?;
    Ok(())
}

/// One curve of push.png: a name, and per force (force, value, error bar half-width).
#[derive(Debug, Clone)]
pub struct PushCurve {
    /// Legend entry, e.g. "policy, sustained push".
    pub name: String,
    /// Dashed (the demonstration) or solid (the policy).
    pub dashed: bool,
    /// (force [N], fall rate, its standard error).
    pub fall: Vec<(f64, f64, f64)>,
    /// (force [N], mean ball distance [m], its std over the episodes).
    pub ball: Vec<(f64, f64, f64)>,
}

/// push.png of `orchestrator eval --push-sweep`: fall rate (left) and ball distance (right) against
/// the push force, one line per source and push mode, error bars over the episodes.
pub fn push_png(curves: &[PushCurve], episodes: u64, path: &Path) -> Result<()> {
    kick_engine::atomic::write_atomic(path, &push_png_bytes(curves, episodes)?)?;
    Ok(())
}

/// The PNG of [`push_png`], as bytes (to write together with other files).
pub fn push_png_bytes(curves: &[PushCurve], episodes: u64) -> Result<Vec<u8>> {
    let (w, h) = (1400u32, 560u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let labels = font_available();
        let panels = root.split_evenly((1, 2));
        type Get = fn(&PushCurve) -> &Vec<(f64, f64, f64)>;
        let kinds: [(&str, &str, Get); 2] = [
            (
                "fall rate (error bar: binomial standard error)",
                "share of episodes that fell",
                |c| &c.fall,
            ),
            (
                "ball distance (error bar: std over episodes)",
                "ball distance [m]",
                |c| &c.ball,
            ),
        ];
        let x1 = curves
            .iter()
            .flat_map(|c| c.fall.iter().map(|p| p.0))
            .fold(1.0f64, f64::max);
        for (k, (panel, (title, y_label, get))) in panels.iter().zip(kinds).enumerate() {
            let y1 = if k == 0 {
                1.0
            } else {
                curves
                    .iter()
                    .flat_map(|c| get(c).iter().map(|p| p.1 + p.2))
                    .fold(0.1f64, f64::max)
            };
            let caption = format!("{title}, {episodes} episodes per force");
            let frame = Frame {
                title: &caption,
                caption_size: 16,
                margin: 12,
                x_label_area: 40,
                x_desc: "push force [N]",
                y_desc: y_label,
            };
            let x = -x1 * 0.03..x1 * 1.03;
            let mut c = framed_axes(panel, &frame, x, -0.03 * y1..y1 * 1.08, None)?;
            for (i, curve) in curves.iter().enumerate() {
                let color = palette(i);
                let pts = get(curve);
                let width = if curve.dashed { 1 } else { 2 };
                let line: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
                let s = if curve.dashed {
                    c.draw_series(DashedLineSeries::new(line, 6, 4, color.stroke_width(width)))?
                } else {
                    c.draw_series(LineSeries::new(line, color.stroke_width(width)))?
                };
                if labels {
                    s.label(curve.name.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 15, y)], color.stroke_width(2))
                    });
                }
                c.draw_series(pts.iter().map(|&(x, y, e)| {
                    plotters::element::ErrorBar::new_vertical(
                        x,
                        y - e,
                        y,
                        y + e,
                        color.stroke_width(1),
                        6,
                    )
                }))?;
            }
            if labels {
                c.configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .position(if k == 0 {
                        SeriesLabelPosition::LowerRight
                    } else {
                        SeriesLabelPosition::UpperRight
                    })
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }
        root.present()?;
    }
    encode_png(&buf, w, h)
}

/// commands.png of `orchestrator eval --command-grid`: the field seen from above (the robot at the
/// origin facing up, its left to the left), per command a dashed ray in the commanded direction and
/// a dot where the ball came to rest (one colour per commanded foot speed); commands the engine could
/// not plan are drawn as grey rays without a dot.
pub fn commands_png_bytes(results: &[crate::commands::CommandResult]) -> Result<Vec<u8>> {
    let (w, h) = (900u32, 900u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let labels = font_available();
        let reach = results
            .iter()
            .filter_map(|r| r.ball_distance)
            .fold(0.5f64, f64::max)
            * 1.15;
        let frame = Frame {
            title: "kicks on command: commanded direction (ray) and where the ball stopped (dot)",
            caption_size: 15,
            margin: 14,
            x_label_area: 40,
            x_desc: "lateral [m]: the robot's left <- 0 -> its right",
            y_desc: "forward [m]",
        };
        let x_num = |v: &f64| format!("{:.1}", -v);
        let mut c = framed_axes(
            &root,
            &frame,
            -reach..reach,
            -0.1 * reach..reach,
            Some(&x_num),
        )?;
        // Plot x is the robot's -y (its left drawn on the left), plot y its x.
        let at = |dist: f64, deg: f64| {
            (
                -dist * deg.to_radians().sin(),
                dist * deg.to_radians().cos(),
            )
        };
        let mut speeds: Vec<f64> = results.iter().map(|r| r.speed).collect();
        speeds.sort_by(f64::total_cmp);
        speeds.dedup();
        let mut directions: Vec<(f64, bool)> = results
            .iter()
            .map(|r| {
                (
                    r.direction_deg,
                    results
                        .iter()
                        .any(|q| q.direction_deg == r.direction_deg && q.unplannable.is_none()),
                )
            })
            .collect();
        directions.sort_by(|a, b| a.0.total_cmp(&b.0));
        directions.dedup_by(|a, b| a.0 == b.0);
        for (deg, planned) in directions {
            let ray = if planned {
                BLACK.mix(0.55)
            } else {
                BLACK.mix(0.2)
            };
            c.draw_series(DashedLineSeries::new(
                vec![(0.0, 0.0), at(reach, deg)],
                5,
                4,
                ray.stroke_width(1),
            ))?;
        }
        for (i, &speed) in speeds.iter().enumerate() {
            let color = palette(i);
            let mine: Vec<&crate::commands::CommandResult> =
                results.iter().filter(|r| r.speed == speed).collect();
            let dots: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| Some(at(r.ball_distance?, r.achieved_deg()?)))
                .collect();
            let s = c.draw_series(dots.iter().map(|&p| Circle::new(p, 6, color.filled())))?;
            if labels && !dots.is_empty() {
                s.label(format!("foot speed {speed:.3} m/s"))
                    .legend(move |(x, y)| Circle::new((x + 7, y), 5, color.filled()));
            }
        }
        if labels {
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::LowerRight)
                .draw()?;
        }
        root.present()?;
    }
    encode_png(&buf, w, h)
}

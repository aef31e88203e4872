//! `sweep plot` end to end (issue 6): a tiny steady sweep run by the real binary on the CPU backend
//! (which plots at its end), `sweep table` on it, then every plot kind checked as a file — PNGs
//! decoded (size, not blank, a heatmap cell's colour against the colour map), SVGs parsed far
//! enough to know they are SVG documents — plus non-finite instances, traces, clear errors, and
//! 10⁶ rows in seconds.

use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::Value as Json;
use sweep::plot::colormap::{Scale, VIRIDIS};
use sweep::plot::data::Metrics;
use sweep::plot::heatmap::{self, Aggregate, Grid, Heatmap, Layout};
use sweep::plot::render::{png_bytes, FAILED, FAILED_HATCH};

use crate::cases::s;
use crate::cases::{col, csv_rows as csv, json, sweep, text};
use sweep::results::cell_label;

/// The shared tiny study ([`crate::cases::tiny_study`]).
fn results() -> &'static Path {
    crate::cases::tiny_study()
}

/// A private copy of the results folder.
fn copy_of(name: &str) -> PathBuf {
    crate::cases::copy_results(results(), name)
}

/// A decoded 8-bit RGB PNG.
pub(crate) struct Image {
    w: u32,
    h: u32,
    rgb: Vec<u8>,
}

impl Image {
    pub(crate) fn at(&self, x: i32, y: i32) -> [u8; 3] {
        let k = (y as usize * self.w as usize + x as usize) * 3;
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }
    /// Variance of the luma over all pixels (0 for a blank image).
    fn variance(&self) -> f64 {
        let n = (self.w * self.h) as f64;
        let luma: Vec<f64> = self
            .rgb
            .chunks(3)
            .map(|c| 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64)
            .collect();
        let mean = luma.iter().sum::<f64>() / n;
        luma.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n
    }
}

fn decode(bytes: &[u8]) -> Image {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .expect("a PNG header");
    let mut buf = vec![0; dec.output_buffer_size().expect("size")];
    let info = dec.next_frame(&mut buf).expect("PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    Image {
        w: info.width,
        h: info.height,
        rgb: buf,
    }
}

/// Checks a PNG file: decodes, has `size`, is not blank; returns it.
pub(crate) fn check_png(p: &Path, size: (u32, u32)) -> Image {
    let img = decode(&fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())));
    assert_eq!((img.w, img.h), size, "{}", p.display());
    let v = img.variance();
    assert!(v > 100.0, "{} looks blank (luma variance {v})", p.display());
    img
}

/// Checks an SVG file: an XML document whose root is `<svg>` of `size`, closed.
pub(crate) fn check_svg(p: &Path, size: (u32, u32)) -> String {
    let t = fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let t = t.trim_start();
    assert!(
        t.starts_with("<svg") || t.starts_with("<?xml"),
        "{}",
        p.display()
    );
    assert!(t.contains("xmlns=\"http://www.w3.org/2000/svg\""));
    assert!(
        t.contains(&format!("width=\"{}\" height=\"{}\"", size.0, size.1)),
        "{}: size",
        p.display()
    );
    assert!(
        t.trim_end().ends_with("</svg>"),
        "{} is not closed",
        p.display()
    );
    assert!(t.matches("<text").count() >= 5, "{}: labels", p.display());
    t.to_string()
}

/// The text elements of an SVG of plotters (each element's content on its own line).
fn svg_texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = t.split_once('>')?.1;
            Some(body.split("</text>").next()?.trim().to_string())
        })
        .collect()
}

/// An NVH limit strictly between the least and greatest N of every window of `dir`.
fn middle_limit(dir: &Path) -> f64 {
    let (h, rows) = csv(&dir.join("metrics.csv"));
    let (cs, cn) = (col(&h, "operating.speed_rpm"), col(&h, "nvh_index"));
    let mut by: std::collections::BTreeMap<String, (f64, f64)> = Default::default();
    for r in &rows {
        let n: f64 = r[cn].parse().unwrap();
        let e = by
            .entry(r[cs].clone())
            .or_insert((f64::INFINITY, f64::NEG_INFINITY));
        *e = (e.0.min(n), e.1.max(n));
    }
    let lo = by.values().map(|v| v.0).fold(f64::NEG_INFINITY, f64::max);
    let hi = by.values().map(|v| v.1).fold(f64::INFINITY, f64::min);
    assert!(lo < hi);
    0.5 * (lo + hi)
}

#[test]
fn sweep_run_plots_and_every_kind_renders_as_png_and_svg() {
    // `sweep run` drew the heatmaps and the isolation curves, and recorded them in the manifest.
    let run = results();
    let m = json(&run.join("manifest.json"));
    let files: Vec<&str> = m["plots"]["files"]
        .as_array()
        .unwrap_or_else(|| panic!("plots in the manifest: {}", m["plots"]))
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert!(
        files.contains(&"plots/heatmap_fuel_index__speed_rpm__slip_rpm.png"),
        "{files:?}"
    );
    assert!(
        files.contains(&"plots/isolation__slip_rpm.png"),
        "{files:?}"
    );
    assert!(m["plots"]["warnings"].as_array().unwrap().is_empty());

    // After `sweep table`, `sweep plot` adds the fronts and the table.
    let dir = copy_of("all-kinds");
    let lim = middle_limit(&dir).to_string();
    let o = sweep(&[
        "table",
        s(&dir),
        "--nvh-max",
        &lim,
        "--smooth",
        "1",
        "--max-step",
        "20",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = sweep(&[
        "plot",
        s(&dir),
        "--format",
        "both",
        "--metric",
        "loss_power_w",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let p = dir.join("plots");
    use sweep::plot::{campbell, closed_loop, closed_loop_tip_in, front, isolation, slip_table};
    let expect: Vec<(&str, (u32, u32))> = vec![
        ("heatmap_fuel_index__speed_rpm__slip_rpm", heatmap::SIZE),
        ("heatmap_nvh_index__speed_rpm__slip_rpm", heatmap::SIZE),
        ("heatmap_loss_power_w__speed_rpm__slip_rpm", heatmap::SIZE),
        ("isolation__slip_rpm", isolation::SIZE),
        ("campbell", campbell::SIZE),
        ("fronts", front::SIZE),
        ("front_01_1250rpm", front::SIZE),
        ("front_02_1350rpm", front::SIZE),
        ("slip_table", slip_table::SIZE),
        ("closed_loop", closed_loop::SIZE),
        ("closed_loop_tip_in", closed_loop_tip_in::SIZE),
    ];
    for (stem, size) in &expect {
        check_png(&p.join(format!("{stem}.png")), *size);
        check_svg(&p.join(format!("{stem}.svg")), *size);
    }
    let index = json(&p.join("index.json"));
    assert_eq!(
        index["files"].as_array().unwrap().len(),
        2 * expect.len(),
        "{index}"
    );
    assert!(index["warnings"].as_array().unwrap().is_empty());
    // The front is labelled with its slips and marks the table's point; the limit is drawn.
    let svg = fs::read_to_string(p.join("front_01_1250rpm.svg")).unwrap();
    assert!(
        svg.contains("table point:") && svg.contains("NVH limit N = "),
        "front legend"
    );
    let texts = svg_texts(&svg);
    let slips = ["0", "10", "20", "30", "40", "50"];
    let labelled = slips
        .iter()
        .filter(|l| texts.iter().any(|t| t == *l))
        .count();
    assert!(labelled >= 3, "slip labels on the front: {texts:?}");
    let svg = fs::read_to_string(p.join("slip_table.svg")).unwrap();
    assert!(
        svg.contains("NVH bound")
            && svg.contains("smoothed")
            && svg.contains("infeasible windows: 0 of 2")
    );
    let svg = fs::read_to_string(p.join("heatmap_fuel_index__speed_rpm__slip_rpm.svg")).unwrap();
    let texts = svg_texts(&svg);
    for want in [
        "fuel index F (–)",
        "engine speed (rpm)",
        "slip setpoint s_req (rpm)",
        "1250",
        "1350",
        "0",
        "50",
    ] {
        assert!(
            texts.iter().any(|t| t == want),
            "heatmap label {want} in {texts:?}"
        );
    }
}

#[test]
fn heatmap_cell_colours_match_their_values_through_the_colour_map() {
    let run = results();
    let img = check_png(
        &run.join("plots/heatmap_fuel_index__speed_rpm__slip_rpm.png"),
        heatmap::SIZE,
    );
    let (h, rows) = csv(&run.join("metrics.csv"));
    let (cs, cp, cf) = (
        col(&h, "operating.speed_rpm"),
        col(&h, "controller.slip_rpm"),
        col(&h, "fuel_index"),
    );
    let speeds = ["1250", "1350"];
    let slips = ["0", "10", "20", "30", "40", "50"];
    let f: Vec<f64> = rows.iter().map(|r| r[cf].parse().unwrap()).collect();
    let scale = Scale::of(f.iter().copied()).unwrap();
    let layout = Layout::new(heatmap::SIZE, speeds.len(), slips.len());
    for (r, v) in rows.iter().zip(&f) {
        let ix = speeds
            .iter()
            .position(|x| *x == cell_label(&r[cs]))
            .unwrap();
        let iy = slips.iter().position(|x| *x == cell_label(&r[cp])).unwrap();
        let (px, py) = layout.cell_center(ix, iy);
        let want = VIRIDIS.rgb(scale.t(*v));
        let got = img.at(px, py);
        assert_eq!(
            got, want,
            "cell speed {} slip {} (F = {v}) at ({px}, {py})",
            r[cs], r[cp]
        );
    }
    // The extremes of the colour bar are the extremes of the map.
    let (bx0, by0, bx1, by1) = layout.colorbar();
    assert_eq!(img.at((bx0 + bx1) / 2, by1 - 1), VIRIDIS.rgb(0.0));
    assert_eq!(img.at((bx0 + bx1) / 2, by0), VIRIDIS.rgb(1.0));
}

#[test]
fn non_finite_instances_are_drawn_as_failed_cells_and_counted() {
    // As the run stage writes them: status non_finite (or infeasible), empty metric cells.
    let dir = copy_of("non-finite");
    let (h, mut rows) = csv(&dir.join("metrics.csv"));
    let (cs, cp, cst) = (
        col(&h, "operating.speed_rpm"),
        col(&h, "controller.slip_rpm"),
        col(&h, "status"),
    );
    let first_metric = cst + 1;
    let failed = [
        ("1250", "10", "non_finite"),
        ("1350", "50", "non_finite"),
        ("1350", "0", "infeasible"),
    ];
    for r in rows.iter_mut() {
        if let Some((_, _, st)) = failed
            .iter()
            .find(|(a, b, _)| cell_label(&r[cs]) == *a && cell_label(&r[cp]) == *b)
        {
            r[cst] = st.to_string();
            for c in r.iter_mut().skip(first_metric) {
                c.clear();
            }
        }
    }
    // And one completed row whose N alone is not finite.
    let cn = col(&h, "nvh_index");
    let odd = rows
        .iter()
        .position(|r| cell_label(&r[cs]) == "1250" && cell_label(&r[cp]) == "30")
        .unwrap();
    rows[odd][cn] = "NaN".into();
    let text_csv = std::iter::once(h.join(","))
        .chain(rows.iter().map(|r| r.join(",")))
        .collect::<Vec<_>>()
        .join("\n")
        + "\n";
    fs::write(dir.join("metrics.csv"), text_csv).unwrap();
    crate::cases::reseal(&dir);

    let o = sweep(&["plot", s(&dir), "--format", "both"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let p = dir.join("plots");
    let img = check_png(
        &p.join("heatmap_fuel_index__speed_rpm__slip_rpm.png"),
        heatmap::SIZE,
    );
    let layout = Layout::new(heatmap::SIZE, 2, 6);
    let slip_ix = |v: &str| {
        ["0", "10", "20", "30", "40", "50"]
            .iter()
            .position(|x| *x == v)
            .unwrap()
    };
    for (sp, sl, _) in failed {
        let ix = if sp == "1250" { 0 } else { 1 };
        let ((x0, y0), (x1, y1)) = layout.cell_rect(ix, slip_ix(sl));
        // Grey and hatched: only the two failed colours inside the cell (off its seams).
        let mut seen = std::collections::BTreeSet::new();
        for y in y0 + 2..y1 - 2 {
            for x in x0 + 2..x1 - 2 {
                seen.insert(img.at(x, y));
            }
        }
        let (g, h) = (FAILED, FAILED_HATCH);
        let want: std::collections::BTreeSet<[u8; 3]> = [[g.0, g.1, g.2], [h.0, h.1, h.2]].into();
        assert_eq!(seen, want, "failed cell {sp} rpm, {sl} rpm slip");
    }
    // Counted in the legend (and the index), for F (3 failed cells) and N (4: the NaN too).
    let svg = fs::read_to_string(p.join("heatmap_fuel_index__speed_rpm__slip_rpm.svg")).unwrap();
    assert!(
        svg.contains("failed or non-finite: 3 of 12 cells (3 of 12 rows"),
        "F legend"
    );
    let svg = fs::read_to_string(p.join("heatmap_nvh_index__speed_rpm__slip_rpm.svg")).unwrap();
    assert!(
        svg.contains("failed or non-finite: 4 of 12 cells (4 of 12 rows"),
        "N legend"
    );
    let index = json(&p.join("index.json"));
    let heat: Vec<&Json> = index["figures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["kind"] == "heatmap")
        .collect();
    assert_eq!(heat[0]["failed_cells"], 3);
    assert_eq!(heat[1]["failed_cells"], 4);
    let iso = index["figures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["kind"] == "isolation")
        .unwrap();
    assert_eq!(
        iso["failed_points"],
        7 * 3,
        "three failed points in each of the 7 panels"
    );

    // The table skips the failed rows; the fronts count them.
    let o = sweep(&["table", s(&dir), "--knee"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = sweep(&["plot", s(&dir)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let index = json(&p.join("index.json"));
    let fronts: Vec<&Json> = index["figures"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["kind"] == "front")
        .collect();
    assert_eq!(fronts.len(), 2);
    assert_eq!(
        (
            fronts[0]["failed_rows"].as_u64(),
            fronts[0]["points"].as_u64()
        ),
        (Some(2), Some(4))
    );
    assert_eq!(
        (
            fronts[1]["failed_rows"].as_u64(),
            fronts[1]["points"].as_u64()
        ),
        (Some(2), Some(4))
    );
}

#[test]
fn traces_plot_as_stacked_panels() {
    let d = std::env::temp_dir().join(format!("sweep-plot-trace-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    let csv_p = d.join("t.csv");
    let o = sweep(&[
        "trace",
        "--set",
        "controller.slip_rpm=20",
        "--every",
        "20",
        "--out",
        s(&csv_p),
        "--plot",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let img = check_png(&d.join("t.png"), sweep::plot::trace::SIZE);
    assert!(img.variance() > 300.0);
    let o = sweep(&[
        "plot",
        "--trace",
        s(&csv_p),
        "--format",
        "svg",
        "--out",
        s(&d.join("again")),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let svg = check_svg(&d.join("again.svg"), sweep::plot::trace::SIZE);
    for want in [
        "speeds",
        "torques",
        "slip vs setpoint",
        "clutch command",
        "time (s)",
        "setpoint",
    ] {
        assert!(svg.contains(want), "trace panel {want}");
    }
    fs::remove_dir_all(&d).unwrap();
}

#[test]
fn plot_errors_name_the_file_and_plot_failures_never_fail_a_run() {
    let e = |o: &std::process::Output| {
        assert_eq!(o.status.code(), Some(1), "{}", text(o));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let dir = copy_of("errors");
    let m = dir.join("metrics.csv");
    let good = fs::read_to_string(&m).unwrap();
    let (good_header, good_rows) = csv(&m);

    let err = e(&sweep(&["plot", s(&dir.join("nope"))]));
    assert!(err.contains("nope does not exist"), "{err}");
    let err = e(&sweep(&["plot", s(&dir), "--metric", "no_such_metric"]));
    assert!(
        err.contains("metrics.csv has no metric column `no_such_metric`"),
        "{err}"
    );
    let err = e(&sweep(&["plot", s(&dir), "--axes", "slip_rpm,phi9"]));
    assert!(err.contains("`phi9` is not an axis"), "{err}");

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[3] = lines[3].replacen(",completed,", ",completed,oops,", 1);
    fs::write(&m, lines.join("\n")).unwrap();
    let err = e(&sweep(&["plot", s(&dir)]));
    assert!(
        err.contains("metrics.csv:4: ") && err.contains("cells, expected"),
        "{err}"
    );
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let cf = col(&good_header, "fuel_index");
    let mut cells = good_rows[1].clone();
    cells[cf] = "one".into();
    lines[2] = cells.join(",");
    fs::write(&m, lines.join("\n")).unwrap();
    let err = e(&sweep(&["plot", s(&dir)]));
    assert!(
        err.contains("metrics.csv:3: column `fuel_index`: `one` is not a number"),
        "{err}"
    );
    fs::remove_file(&m).unwrap();
    let err = e(&sweep(&["plot", s(&dir)]));
    assert!(
        err.contains("cannot read") && err.contains("metrics.csv"),
        "{err}"
    );

    fs::write(&m, &good).unwrap();
    fs::write(dir.join("pareto.csv"), "window,speed_rpm,rank\nx,1\n").unwrap();
    let err = e(&sweep(&["plot", s(&dir)]));
    assert!(err.contains("pareto.csv:2: 2 cells, expected 3"), "{err}");
    fs::remove_file(dir.join("pareto.csv")).unwrap();

    let t = dir.join("trace.csv");
    let err = e(&sweep(&["plot", "--trace", s(&t)]));
    assert!(err.contains("trace.csv"), "{err}");
    fs::write(&t, "t_s,w_pump_rpm\n0,1\n").unwrap();
    let err = e(&sweep(&["plot", "--trace", s(&t)]));
    assert!(
        err.contains("trace.csv has no column `w_plate_rpm`"),
        "{err}"
    );

    // `sweep run`: a plot failure is a warning recorded in the manifest, the run still succeeds;
    // --no-plots draws nothing.
    let grid = dir.with_file_name("tiny.toml");
    fs::write(
        &grid,
        crate::cases::TINY_GRID.replace("[0, 10, 20, 30, 40, 50]", "[0, 40]"),
    )
    .unwrap();
    let out = dir.with_file_name("blocked");
    let _ = fs::remove_dir_all(&out);
    fs::create_dir_all(&out).unwrap();
    fs::write(out.join("plots"), "a file where the plots folder goes").unwrap();
    let o = sweep(&["run", s(&grid), "--backend", "cpu", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(
        text(&o).contains("warning: plotting failed (the results are complete)"),
        "{}",
        text(&o)
    );
    let m = json(&out.join("manifest.json"));
    assert!(
        m["plots"]["error"].as_str().unwrap().contains("plots"),
        "{}",
        m["plots"]
    );
    assert_eq!(m["state"], "complete");
    let out = dir.with_file_name("no-plots");
    let _ = fs::remove_dir_all(&out);
    let o = sweep(&[
        "run",
        s(&grid),
        "--backend",
        "cpu",
        "--out",
        s(&out),
        "--no-plots",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(!out.join("plots").exists());
    assert!(json(&out.join("manifest.json"))["plots"].is_null());
}

// ---------------------------------------------------------------------------------------------
// 10⁶ rows
// ---------------------------------------------------------------------------------------------

/// A metrics.csv of `n³` rows (speed × slip × φ1, `n` values each) generated on the fly; every
/// 997th instance is non-finite (empty cells), as the run stage writes it.
struct Synthetic {
    n: usize,
    row: usize,
    buf: Vec<u8>,
    pos: usize,
}

const SYN_HEADER: &str = "id,operating.speed_rpm,controller.slip_rpm,damper.phi1_deg,window,window_lo_rpm,window_hi_rpm,status,fuel_index,nvh_index,level_engine_db,level_input_db,level_diff_db,level_rim_db,isolation_input_db,isolation_diff_db,isolation_rim_db\n";

impl Synthetic {
    fn new(n: usize) -> Self {
        Self {
            n,
            row: 0,
            buf: SYN_HEADER.as_bytes().to_vec(),
            pos: 0,
        }
    }
    fn fill(&mut self) {
        use std::fmt::Write;
        let n = self.n;
        let mut s = String::with_capacity(64 * 1024);
        while s.len() < 60 * 1024 && self.row < n * n * n {
            let k = self.row;
            let (i, j, l) = (k / (n * n), (k / n) % n, k % n);
            let speed = 1000 + 10 * i;
            let slip = j as f64 * 0.5;
            let phi = 8.0 + 0.2 * l as f64;
            if k % 997 == 5 {
                writeln!(s, "{k:016x},{speed},{slip},{phi},0,,,non_finite,,,,,,,,,").unwrap();
            } else {
                let f = 1.0 + 0.001 * slip + 1e-5 * phi;
                let nv = 0.2 / (1.0 + 0.05 * slip) + 0.001 * phi + 1e-5 * speed as f64;
                let lev = 50.0 - 0.01 * (speed as f64 - 1000.0);
                writeln!(
                    s,
                    "{k:016x},{speed},{slip},{phi},0,,,completed,{f},{nv},{lev},{},{},{},{},{},{}",
                    lev - 5.0 - 0.2 * slip,
                    lev - 12.0 - 0.3 * slip,
                    lev - 30.0 - 0.4 * slip,
                    5.0 + 0.2 * slip,
                    12.0 + 0.3 * slip,
                    30.0 + 0.4 * slip
                )
                .unwrap();
            }
            self.row += 1;
        }
        self.buf = s.into_bytes();
        self.pos = 0;
    }
}

impl Read for Synthetic {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        if self.pos == self.buf.len() {
            self.fill();
        }
        let k = out.len().min(self.buf.len() - self.pos);
        out[..k].copy_from_slice(&self.buf[self.pos..self.pos + k]);
        self.pos += k;
        Ok(k)
    }
}

#[test]
fn a_million_rows_load_and_plot() {
    let wanted: Vec<String> = ["fuel_index", "nvh_index"]
        .iter()
        .map(|s| s.to_string())
        .chain(sweep::plot::isolation::columns())
        .collect();
    let tg = Instant::now();
    let bytes_csv = std::io::copy(&mut Synthetic::new(100), &mut std::io::sink()).unwrap();
    let generate = tg.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let m = Metrics::from_reader(
        Path::new("synthetic.csv"),
        std::io::BufReader::with_capacity(1 << 20, Synthetic::new(100)),
        &wanted,
    )
    .unwrap();
    let parse = t0.elapsed().as_secs_f64() - generate;
    assert_eq!(m.rows, 1_000_000);
    assert_eq!(m.status_counts["non_finite"], 1_000_000usize.div_ceil(997));

    let t1 = Instant::now();
    let (speed, slip, phi) = (
        m.axis("operating.speed_rpm").unwrap(),
        m.axis("controller.slip_rpm").unwrap(),
        m.axis("damper.phi1_deg").unwrap(),
    );
    let mut bytes = 0;
    for metric in ["fuel_index", "nvh_index"] {
        for (x, y) in [(speed, slip), (speed, phi), (slip, phi)] {
            let g = Grid::new(&m, metric, x, y, Aggregate::Mean).unwrap();
            assert_eq!(g.counts().0, 0, "every cell has finite rows");
            bytes += png_bytes(&Heatmap {
                grid: &g,
                subtitle: "10⁶ rows".into(),
                overlay: None,
            })
            .unwrap()
            .len();
        }
    }
    let iso = sweep::plot::isolation::Isolation::new(&m, speed, Some(slip)).unwrap();
    bytes += png_bytes(&sweep::plot::isolation::IsolationFigure {
        data: &iso,
        subtitle: String::new(),
    })
    .unwrap()
    .len();
    // One window holding all 10⁶ instances: the cloud is thinned, never drawn point by point.
    let (f, n) = (
        m.values("fuel_index").unwrap(),
        m.values("nvh_index").unwrap(),
    );
    let all: Vec<(f64, f64)> = f
        .iter()
        .zip(n)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| (*a, *b))
        .collect();
    let fronts = sweep::plot::front::Fronts {
        objectives: ["fuel_index".into(), "nvh_index".into()],
        decision: vec!["controller.slip_rpm".into()],
        labels_are: "slip setpoint (rpm)".into(),
        limit: None,
        windows: vec![sweep::plot::front::WindowFront {
            key: "all".into(),
            rank1: (0..20)
                .map(|k| sweep::plot::front::FrontPoint {
                    f: 1.0 + 0.0025 * k as f64,
                    n: 0.2 / (1.0 + 0.125 * k as f64),
                    label: format!("{}", 2.5 * k as f64),
                })
                .collect(),
            failed_rows: m.rows - all.len(),
            all,
            ..Default::default()
        }],
    };
    bytes += png_bytes(&sweep::plot::front::WindowFigure {
        fronts: &fronts,
        window: 0,
        subtitle: String::new(),
    })
    .unwrap()
    .len();
    let draw = t1.elapsed().as_secs_f64();
    eprintln!(
        "10⁶ rows ({} MB of CSV, generated in {generate:.2} s): parsing {parse:.2} s, 6 heatmaps + isolation + a front of 10⁶ points {draw:.2} s ({} KB of PNG)",
        bytes_csv / 1_000_000,
        bytes / 1024
    );
    // No bound on the times: speed is measured in benchmarks, not asserted in tests (the README
    // quotes these printed numbers). What is checked is that 10⁶ rows load and draw at all.
    assert!(bytes > 0);
}

/// The README's 10⁶-row figure, end to end on disk (`cargo test --release -- --ignored
/// plot::bench --nocapture`): a results folder of 100 speeds × 100 slips × 100 φ_1 with every
/// column of a real metrics.csv (~0.5 GB), `sweep plot` on it, then `sweep table --knee` and
/// `sweep plot` again with the 100 windows' fronts.
#[test]
#[ignore]
fn bench_a_million_row_results_folder() {
    let src = results();
    let (h, rows) = csv(&src.join("metrics.csv"));
    let d = std::env::temp_dir().join("sweep-plot-bench");
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    let (cst, cf, cn) = (
        col(&h, "status"),
        col(&h, "fuel_index"),
        col(&h, "nvh_index"),
    );
    let mut header = vec![
        "id",
        "operating.speed_rpm",
        "controller.slip_rpm",
        "damper.phi1_deg",
    ];
    header.extend(h[3..].iter().map(String::as_str));
    let t = Instant::now();
    {
        use std::io::Write;
        let mut w = std::io::BufWriter::new(fs::File::create(d.join("metrics.csv")).unwrap());
        writeln!(w, "{}", header.join(",")).unwrap();
        for k in 0..1_000_000usize {
            let (i, j, l) = (k / 10_000, (k / 100) % 100, k % 100);
            let tpl = &rows[(i + j) % rows.len()];
            let mut cells: Vec<String> = vec![
                format!("{k:016x}"),
                format!("{}", 1000 + 10 * i),
                format!("{}", j as f64 * 0.5),
                format!("{}", 8.0 + 0.2 * l as f64),
            ];
            cells.extend(tpl[3..].iter().cloned());
            let c = |x: usize| x + 1; // one more axis than the template
            if k % 997 == 5 {
                cells[c(cst)] = "non_finite".into();
                for x in cells.iter_mut().skip(c(cst) + 1) {
                    x.clear();
                }
            } else {
                let f: f64 = tpl[cf].parse().unwrap();
                let n: f64 = tpl[cn].parse().unwrap();
                cells[c(cf)] = format!("{}", f + 1e-3 * j as f64 + 1e-5 * l as f64);
                cells[c(cn)] = format!("{}", n / (1.0 + 0.05 * j as f64) + 1e-4 * l as f64);
            }
            writeln!(w, "{}", cells.join(",")).unwrap();
        }
    }
    fs::copy(src.join("manifest.json"), d.join("manifest.json")).unwrap();
    let mb = fs::metadata(d.join("metrics.csv")).unwrap().len() / 1_000_000;
    eprintln!("bench: wrote {mb} MB in {:.1} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let o = sweep(&["plot", s(&d)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    eprintln!(
        "bench: sweep plot {:.2} s wall\n{}",
        t.elapsed().as_secs_f64(),
        text(&o)
    );
    let t = Instant::now();
    let o = sweep(&["table", s(&d), "--knee"]);
    eprintln!(
        "bench: sweep table --knee {:.2} s wall (exit {:?})",
        t.elapsed().as_secs_f64(),
        o.status.code()
    );
    let t = Instant::now();
    let o = sweep(&["plot", s(&d)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    eprintln!(
        "bench: sweep plot with fronts {:.2} s wall\n{}",
        t.elapsed().as_secs_f64(),
        text(&o)
    );
    fs::remove_dir_all(&d).unwrap();
}

/// A design study of `designs` `(k1, φ1, φ2)` (N m/deg, deg, deg) × two speeds × slip 0–50 rpm,
/// `F = 1 + a + 0.001 s`, `N = b c_k / (1 + 0.05 s)` with `(a, b)` per design and the rule
/// "least F subject to N ≤ 0.05" per window: a design with `b c_k > 0.175` cannot meet the limit
/// at any slip, so it is infeasible. `sweep table`, then the plots as `sweep run` ends them.
fn design_study(name: &str, axes_used: usize, designs: &[([f64; 3], f64, f64)]) -> PathBuf {
    let all_axes = ["damper.k1_nm_per_deg", "damper.phi1_deg", "damper.phi2_deg"];
    let mut axes: Vec<&str> = all_axes[..axes_used].to_vec();
    axes.extend(["operating.speed_rpm", "controller.slip_rpm"]);
    let mut rows = Vec::new();
    for (v, a, b) in designs {
        for (sp, c) in [(1000.0, 1.0), (1400.0, 0.8)] {
            for s in (0..=50).step_by(10) {
                let s = s as f64;
                let mut values = v[..axes_used].to_vec();
                values.extend([sp, s]);
                rows.push((values, 1.0 + a + 0.001 * s, b * c / (1.0 + 0.05 * s)));
            }
        }
    }
    let objectives = serde_json::json!({"minimise": ["fuel_index", "nvh_index"],
        "decision": ["controller.slip_rpm"], "design": all_axes[..axes_used],
        "calibration": ["controller.slip_rpm"], "design_rule": "knee"});
    let table = serde_json::json!({"rule": "min_subject_to", "minimise": "fuel_index",
        "subject_to": [["nvh_index", 0.05]]});
    let dir = crate::design::synthetic(name, &axes, &rows, objectives, table);
    crate::design::table(&dir);
    let (line, ok) = sweep::plot::after_run(&dir, sweep::plot::Format::Both);
    assert!(ok, "{line}");
    dir
}

/// The files `manifest.json` records under `plots`.
fn manifest_plot_files(dir: &Path) -> Vec<String> {
    json(&dir.join("manifest.json"))["plots"]["files"]
        .as_array()
        .expect("plots.files")
        .iter()
        .map(|f| f.as_str().unwrap().to_string())
        .collect()
}

/// Whether `got` is the chosen marker's red (to 40 per channel: the ring's anti-aliased edge).
fn is_chosen_red(got: [u8; 3]) -> bool {
    let want = sweep::plot::front::CHOSEN;
    [want.0, want.1, want.2]
        .iter()
        .zip(got)
        .all(|(w, g)| (*w as i32 - g as i32).abs() <= 40)
}

#[test]
fn a_design_study_plots_its_front_and_score_heatmaps_with_the_chosen_design_marked() {
    // 3 × 2 × 2 designs; k1 = 18 with φ1 = 30 has b = 0.5: infeasible for both φ2.
    let mut designs = Vec::new();
    for k1 in [10.0, 14.0, 18.0] {
        for phi1 in [20.0, 30.0] {
            for phi2 in [40.0, 50.0] {
                let a = 0.0005 * (k1 - 10.0)
                    + 0.001 * (phi1 - 20.0) / 10.0
                    + 0.0002 * (phi2 - 40.0) / 10.0;
                let b = if k1 == 18.0 && phi1 == 30.0 {
                    0.5
                } else {
                    0.16 - 0.004 * (k1 - 10.0)
                        - 0.01 * (phi1 - 20.0) / 10.0
                        - 0.005 * (phi2 - 40.0) / 10.0
                };
                designs.push(([k1, phi1, phi2], a, b));
            }
        }
    }
    let dir = design_study("plot-design-3axes", 3, &designs);
    let files = manifest_plot_files(&dir);
    let heat = |score: &str| format!("plots/design_heatmap_{score}__k1_nm_per_deg__phi1_deg");
    for stem in ["plots/design_front".to_string(), heat("fuel"), heat("nvh")] {
        for ext in ["png", "svg"] {
            let f = format!("{stem}.{ext}");
            assert!(files.contains(&f), "manifest lists {f}: {files:?}");
        }
    }
    let recs = crate::design::records(&dir, "designs.csv");
    assert_eq!(recs.iter().filter(|r| r["feasible"] == "false").count(), 2);
    let chosen = recs
        .iter()
        .find(|r| r["chosen"] == "true")
        .expect("a chosen design");
    let level = |axis: &str, values: &[f64]| {
        let v: f64 = chosen[axis].parse().unwrap();
        values.iter().position(|x| *x == v).unwrap()
    };
    let (cx, cy) = (
        level("damper.k1_nm_per_deg", &[10.0, 14.0, 18.0]),
        level("damper.phi1_deg", &[20.0, 30.0]),
    );
    let phi2 = cell_label(&chosen["damper.phi2_deg"]);

    // Heatmaps: the chosen cell ringed in red (and only it), the infeasible cell hatched grey,
    // the others through the colour map; φ2 held at the chosen design's value, said in the title.
    let layout = Layout::new(heatmap::SIZE, 3, 2);
    let ring = sweep::plot::heatmap::Overlay::ring_px(&layout);
    for (score, col) in [("fuel", "F_weighted"), ("nvh", "N_weighted")] {
        let img = check_png(&dir.join(format!("{}.png", heat(score))), heatmap::SIZE);
        let ringed = |ix: usize, iy: usize| {
            let (px, py) = layout.cell_center(ix, iy);
            (-1..=1).any(|d| is_chosen_red(img.at(px + ring + d, py)))
                && (-1..=1).any(|d| is_chosen_red(img.at(px, py - ring + d)))
        };
        for ix in 0..3 {
            for iy in 0..2 {
                assert_eq!(
                    ringed(ix, iy),
                    (ix, iy) == (cx, cy),
                    "{score}: ring at cell ({ix}, {iy}); chosen ({cx}, {cy})"
                );
            }
        }
        let (px, py) = layout.cell_center(2, 1);
        let got = img.at(px, py);
        assert!(
            got == [FAILED.0, FAILED.1, FAILED.2]
                || got == [FAILED_HATCH.0, FAILED_HATCH.1, FAILED_HATCH.2],
            "{score}: the infeasible design k1 = 18, φ1 = 30 is hatched, got {got:?}"
        );
        // (At the held φ2 one of the two infeasible designs is shown.)
        // The chosen cell's centre is its score's colour (the ring leaves it visible).
        let held: Vec<&std::collections::BTreeMap<String, String>> = recs
            .iter()
            .filter(|r| cell_label(&r["damper.phi2_deg"]) == phi2 && r["feasible"] == "true")
            .collect();
        let vals: Vec<f64> = held.iter().map(|r| r[col].parse().unwrap()).collect();
        let scale = Scale::of(vals.iter().copied()).unwrap();
        let v: f64 = chosen[col].parse().unwrap();
        let (px, py) = layout.cell_center(cx, cy);
        assert_eq!(
            img.at(px, py),
            VIRIDIS.rgb(scale.t(v)),
            "{score}: chosen cell's colour"
        );
        let svg = check_svg(&dir.join(format!("{}.svg", heat(score))), heatmap::SIZE);
        let texts = svg_texts(&svg);
        assert!(
            texts.iter().any(
                |t| t.contains(&format!("phi2_deg = {phi2} (the chosen design"))
                    && t.contains("weighted")
            ),
            "{score}: title names the held axis: {texts:?}"
        );
        assert!(
            texts
                .iter()
                .any(|t| t.starts_with("infeasible design (no score): 1 of 6 cells")),
            "{score}: {texts:?}"
        );
    }

    // The front: the chosen design named, the infeasible ones listed, not drawn.
    check_png(
        &dir.join("plots/design_front.png"),
        sweep::plot::design::SIZE,
    );
    let svg = check_svg(
        &dir.join("plots/design_front.svg"),
        sweep::plot::design::SIZE,
    );
    let texts = svg_texts(&svg);
    let name = format!(
        "k1_nm_per_deg = {}, phi1_deg = {}, phi2_deg = {phi2}",
        cell_label(&chosen["damper.k1_nm_per_deg"]),
        cell_label(&chosen["damper.phi1_deg"])
    );
    assert!(texts.contains(&name), "chosen label: {texts:?}");
    assert!(texts
        .iter()
        .any(|t| t.starts_with("infeasible designs, not drawn (2)")));
    for phi2 in ["40", "50"] {
        let want = format!("k1_nm_per_deg = 18, phi1_deg = 30, phi2_deg = {phi2}: fails");
        assert!(
            texts.iter().any(|t| t.starts_with(&want)),
            "{want}: {texts:?}"
        );
    }
    let front = recs.iter().filter(|r| r["on_front"] == "true").count();
    assert!(
        texts
            .iter()
            .any(|t| t.starts_with(&format!("design front in (F, N) weighted ({front})"))),
        "{texts:?}"
    );
    // One ring of the chosen marker's radius and colour (besides its legend sample).
    let rings = svg
        .matches(&format!("r=\"{}\"", sweep::plot::front::CHOSEN_RING_PX))
        .count();
    assert_eq!(rings, 1, "one chosen ring in the design front");
}

#[test]
fn a_design_study_of_one_axis_plots_its_scores_as_lines() {
    let designs: Vec<([f64; 3], f64, f64)> = [10.0, 14.0, 18.0, 22.0]
        .iter()
        .map(|&k1| {
            (
                [k1, 0.0, 0.0],
                0.001 * (k1 - 10.0),
                if k1 == 22.0 {
                    0.5
                } else {
                    0.16 - 0.004 * (k1 - 10.0)
                },
            )
        })
        .collect();
    let dir = design_study("plot-design-1axis", 1, &designs);
    let files = manifest_plot_files(&dir);
    for f in [
        "plots/design_front.png",
        "plots/design_scores__k1_nm_per_deg.png",
        "plots/design_scores__k1_nm_per_deg.svg",
    ] {
        assert!(
            files.contains(&f.to_string()),
            "manifest lists {f}: {files:?}"
        );
    }
    assert!(
        !files.iter().any(|f| f.contains("design_heatmap")),
        "{files:?}"
    );
    check_png(
        &dir.join("plots/design_scores__k1_nm_per_deg.png"),
        sweep::plot::design::SIZE,
    );
    let svg = check_svg(
        &dir.join("plots/design_scores__k1_nm_per_deg.svg"),
        sweep::plot::design::SIZE,
    );
    let texts = svg_texts(&svg);
    let recs = crate::design::records(&dir, "designs.csv");
    let chosen = recs
        .iter()
        .find(|r| r["chosen"] == "true")
        .expect("a chosen design");
    let want = format!(
        "chosen design: k1_nm_per_deg = {}",
        cell_label(&chosen["damper.k1_nm_per_deg"])
    );
    assert_eq!(
        texts.iter().filter(|t| **t == want).count(),
        2,
        "{want} in both panels: {texts:?}"
    );
    assert_eq!(
        texts
            .iter()
            .filter(|t| t.starts_with("infeasible design, no score (1)"))
            .count(),
        2,
        "k1 = 22 infeasible, in both panels: {texts:?}"
    );
}

/// The tip-in replays' figure (`plots/closed_loop_tip_in.png`): a bar per policy and case of the
/// peak slip error and the recovery time, a cross where a replay did not recover, cases that did not
/// run counted in the caption. From a `closed_loop_tip_in.csv` written here with the schema's
/// columns: two cases that ran (one `map` replay not recovered), one beyond full load.
#[test]
fn tip_in_replays_plot_one_bar_per_policy_and_case() {
    use sweep::plot::closed_loop_tip_in::{TipInFigure, TipIns, SIZE};
    use sweep::results::schema::{names, CLOSED_LOOP_TIP_IN_COLUMNS};
    let dir = crate::cases::scratch_dir("plot", "tip-in");
    let header = names(&CLOSED_LOOP_TIP_IN_COLUMNS);
    let cell = |name: &str, row: &[(&str, &str)]| -> String {
        row.iter()
            .find(|(k, _)| *k == name)
            .map_or(String::new(), |(_, v)| v.to_string())
    };
    let mut text = header.join(",") + "\n";
    let ran =
        |variant: &'static str, speed: &'static str, peak: &'static str, rec: &'static str| {
            vec![
                ("variant", variant),
                ("speed_rpm", speed),
                ("from_torque_nm", "100.0"),
                ("to_torque_nm", "150.0"),
                ("status", "completed"),
                ("slip_err_peak_rpm", peak),
                ("recovered", if rec.is_empty() { "false" } else { "true" }),
                ("recovery_s", rec),
            ]
        };
    let rows = vec![
        ran("locked", "1100.0", "6.6", "0.63"),
        ran("constant", "1100.0", "8.3", "0.57"),
        ran("map", "1100.0", "7.6", "0.63"),
        ran("locked", "1500.0", "8.1", "0.48"),
        ran("constant", "1500.0", "3.9", "0.76"),
        ran("map", "1500.0", "-4.1", ""),
        vec![
            ("variant", "map"),
            ("speed_rpm", "1100.0"),
            ("from_torque_nm", "150.0"),
            ("to_torque_nm", "200.0"),
            ("status", "not_run"),
        ],
    ];
    for r in &rows {
        let cells: Vec<String> = header.iter().map(|h| cell(h, r)).collect();
        text += &(cells.join(",") + "\n");
    }
    fs::write(dir.join("closed_loop_tip_in.csv"), text).unwrap();
    let t = TipIns::load(&dir).unwrap().expect("cases that ran");
    assert_eq!(t.variants, ["locked", "constant", "map"]);
    assert_eq!(t.not_run, 1);
    let labels: Vec<&str> = t.cases.iter().map(|c| c.label.as_str()).collect();
    assert_eq!(
        labels,
        ["1100 rpm, 100 → 150 N m", "1500 rpm, 100 → 150 N m"]
    );
    assert_eq!(t.cases[1].bars[2].recovery_s, None);
    assert_eq!(t.cases[1].bars[2].slip_err_peak_rpm, -4.1);
    let fig = TipInFigure {
        data: &t,
        subtitle: "tip-in test".into(),
    };
    let stem = dir.join("closed_loop_tip_in");
    sweep::plot::render::save(&fig, &stem, sweep::plot::Format::Both).unwrap();
    let img = check_png(&stem.with_extension("png"), SIZE);
    let svg = check_svg(&stem.with_extension("svg"), SIZE);
    let texts = svg_texts(&svg);
    for want in [
        "1100 rpm, 100 → 150 N m",
        "1500 rpm, 100 → 150 N m",
        "locked",
        "constant",
        "map",
        "not recovered",
        "peak slip error (rpm)",
        "recovery time (s)",
    ] {
        assert!(texts.iter().any(|t| t == want), "{want} in {texts:?}");
    }
    assert!(
        svg.contains("(1 replays not run: beyond full load)"),
        "caption"
    );
    // The constant-slip bars are drawn in their colour (red, 210 30 40).
    let red = (0..img.h as i32)
        .flat_map(|y| (0..img.w as i32).map(move |x| (x, y)))
        .filter(|&(x, y)| img.at(x, y) == [210, 30, 40])
        .count();
    assert!(red > 500, "{red} red pixels");
    fs::remove_dir_all(&dir).unwrap();
}

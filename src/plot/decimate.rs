//! Keeping large inputs cheap to draw without changing the picture: a scatter keeps one point per
//! small pixel bin, a time series keeps the first, least, greatest and last sample of each pixel
//! column (so oscillations keep their envelope).

/// The points of `pts` that fall in distinct bins of a `bins_x × bins_y` grid over
/// `[x0, x1] × [y0, y1]` (the first point of each bin is kept; points outside or non-finite are
/// dropped). At most `bins_x · bins_y` points come back, whatever the input size.
pub fn thin_scatter(
    pts: &[(f64, f64)],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    bins_x: usize,
    bins_y: usize,
) -> Vec<(f64, f64)> {
    let (bx, by) = (bins_x.max(1), bins_y.max(1));
    let sx = if x1 > x0 { bx as f64 / (x1 - x0) } else { 0.0 };
    let sy = if y1 > y0 { by as f64 / (y1 - y0) } else { 0.0 };
    let mut seen = vec![false; bx * by];
    let mut out = Vec::new();
    for &(x, y) in pts {
        if !(x.is_finite() && y.is_finite()) || x < x0 || x > x1 || y < y0 || y > y1 {
            continue;
        }
        let i = (((x - x0) * sx) as usize).min(bx - 1);
        let j = (((y - y0) * sy) as usize).min(by - 1);
        let k = j * bx + i;
        if !seen[k] {
            seen[k] = true;
            out.push((x, y));
        }
    }
    out
}

/// Min/max decimation of a series `(t, y)` sorted by `t` onto `columns` pixel columns over
/// `[t0, t1]`: each column keeps its first, least, greatest and last sample in time order; a NaN
/// sample ends a run (the series is returned as runs of finite points).
pub fn envelope(
    t: &[f64],
    y: &[f64],
    (t0, t1): (f64, f64),
    columns: usize,
) -> Vec<Vec<(f64, f64)>> {
    let cols = columns.max(1);
    let scale = if t1 > t0 {
        cols as f64 / (t1 - t0)
    } else {
        0.0
    };
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    // The samples of the current column: first, min, max, last (indices into t/y).
    let mut col: Option<(usize, [usize; 4])> = None;
    let flush = |run: &mut Vec<(f64, f64)>, c: &Option<(usize, [usize; 4])>| {
        if let Some((_, ix)) = c {
            let mut ix = *ix;
            ix.sort_unstable();
            let mut prev = usize::MAX;
            for i in ix {
                if i != prev {
                    run.push((t[i], y[i]));
                    prev = i;
                }
            }
        }
    };
    for i in 0..t.len().min(y.len()) {
        if !(t[i].is_finite() && y[i].is_finite()) {
            flush(&mut run, &col);
            col = None;
            if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
            continue;
        }
        let c = (((t[i] - t0) * scale).max(0.0) as usize).min(cols - 1);
        match &mut col {
            Some((cc, ix)) if *cc == c => {
                if y[i] < y[ix[1]] {
                    ix[1] = i;
                }
                if y[i] > y[ix[2]] {
                    ix[2] = i;
                }
                ix[3] = i;
            }
            _ => {
                flush(&mut run, &col);
                col = Some((c, [i; 4]));
            }
        }
    }
    flush(&mut run, &col);
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scatter_is_bounded_by_the_bins() {
        let pts: Vec<(f64, f64)> = (0..1_000_000)
            .map(|k| ((k % 1000) as f64 / 999.0, (k / 1000) as f64 / 999.0))
            .collect();
        let kept = thin_scatter(&pts, (0.0, 1.0), (0.0, 1.0), 300, 200);
        assert_eq!(kept.len(), 300 * 200);
        let spread: Vec<(f64, f64)> = (0..10).map(|k| (k as f64 / 9.0, k as f64 / 9.0)).collect();
        let few = thin_scatter(&spread, (0.0, 1.0), (0.0, 1.0), 300, 200);
        assert_eq!(few.len(), 10, "sparse points are all kept");
    }

    #[test]
    fn envelope_keeps_extremes_and_splits_at_nan() {
        let t: Vec<f64> = (0..10_000).map(|k| k as f64 * 1e-3).collect();
        let mut y: Vec<f64> = t
            .iter()
            .map(|t| (2.0 * std::f64::consts::PI * 50.0 * t).sin())
            .collect();
        y[5000] = f64::NAN;
        let runs = envelope(&t, &y, (0.0, 10.0), 100);
        assert_eq!(runs.len(), 2);
        let n: usize = runs.iter().map(Vec::len).sum();
        assert!(n <= 4 * 101, "{n}");
        let max = runs.iter().flatten().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = runs.iter().flatten().map(|p| p.1).fold(f64::MAX, f64::min);
        assert!(
            max > 0.99 && min < -0.99,
            "the envelope survives: {min} {max}"
        );
    }
}

//! What `sweep table` writes and prints: pareto.csv, slip_table.csv, slip_table.json,
//! closed_loop.csv, the `## Slip table` section of summary.md, and the terminal text.

use std::fs;
use std::path::Path;

use serde_json::json;

use crate::results::{schema, write_atomic, write_csv, SUMMARY};

use super::{
    active_text, calibration, csv_safe, fmt_opt, infeasible_text, number_cell, table_err,
    DesignReport, TableError, TableReport, CLOSED_LOOP_CSV, HV_STRIDES, PARETO_CSV, TABLE_CSV,
    TABLE_DCM, TABLE_JSON, TABLE_MATRIX_CSV,
};
use crate::decide::window::f4;

fn io(p: &Path) -> impl FnOnce(std::io::Error) -> TableError + '_ {
    move |source| TableError::Write {
        path: p.to_path_buf(),
        source,
    }
}

pub(super) fn write_outputs(
    r: &TableReport,
    pareto_rows: &[Vec<String>],
    decision: &[&str],
) -> Result<(), TableError> {
    let dir = &r.dir;
    let mut h: Vec<&str> = schema::names(&schema::PARETO_LEAD);
    h.extend([
        r.objectives[0].as_str(),
        &r.objectives[1],
        schema::PARETO_IDS.name,
    ]);
    h.extend(decision.iter().copied());
    let p = dir.join(PARETO_CSV);
    write_csv(&p, &h, pareto_rows.iter().cloned()).map_err(table_err)?;

    let th = schema::names(&schema::SLIP_TABLE_COLUMNS);
    let rows = r.windows.iter().map(|w| {
        vec![
            csv_safe(&w.key),
            fmt_opt(w.speed_rpm),
            w.points.to_string(),
            w.raw_id.clone().unwrap_or_default(),
            fmt_opt(w.raw_slip_rpm),
            fmt_opt(w.raw_f),
            fmt_opt(w.raw_n),
            fmt_opt(w.nvh_lower_bound_rpm),
            fmt_opt(w.smoothed_slip_rpm),
            fmt_opt(w.smoothed_f),
            fmt_opt(w.smoothed_n),
            w.smoothed_meets_limit
                .map(|b| b.to_string())
                .unwrap_or_default(),
            w.active
                .as_ref()
                .map(|a| active_text(a, &r.table_axes))
                .unwrap_or_default(),
            csv_safe(&infeasible_text(w)),
        ]
    });
    let p = dir.join(TABLE_CSV);
    write_csv(&p, &th, rows).map_err(table_err)?;

    let j = json!({
        "tool": format!("sweep {}", env!("CARGO_PKG_VERSION")),
        "rule": r.rule.to_string(),
        "rule_spec": r.rule,
        "rule_source": r.rule_source,
        "objectives": r.objectives,
        "decision": r.decision,
        "grouping": r.grouping,
        "smoothing": r.smoothing,
        "smoothing_note": r.smoothing_note,
        "windows": r.windows,
        "closed_loop": r.closed_loop,
        "closed_loop_note": r.closed_loop_note,
    });
    if let Some(c) = &r.closed_loop {
        let (h, rows) = crate::decide::closed_loop::csv_rows(c);
        let p = dir.join(CLOSED_LOOP_CSV);
        write_csv(&p, &h, rows).map_err(table_err)?;
        if let Ok(t) = &c.tip_in {
            let (h, rows) = crate::decide::closed_loop_tip_in::csv_rows(t);
            let p = dir.join(schema::CLOSED_LOOP_TIP_IN_CSV);
            write_csv(&p, &h, rows).map_err(table_err)?;
        }
    }
    let mut j = j;
    if let Some(d) = &r.design {
        j["design"] = serde_json::to_value(d).expect("serialisable");
        let (h, rows) = design_csv(d);
        let p = dir.join(schema::DESIGNS_CSV);
        write_csv(&p, &h, rows).map_err(table_err)?;
    }
    if let Ok(t) = &r.calibration {
        let (h, rows) = calibration::matrix_csv(t);
        let p = dir.join(TABLE_MATRIX_CSV);
        write_csv(&p, &h, rows).map_err(table_err)?;
        if let Some(text) = calibration::dcm(t) {
            let p = dir.join(TABLE_DCM);
            write_atomic(&p, text.as_bytes()).map_err(io(&p))?;
        }
    }
    let p = dir.join(TABLE_JSON);
    let text = serde_json::to_string_pretty(&j).expect("serialisable") + "\n";
    write_atomic(&p, text.as_bytes()).map_err(io(&p))?;

    let p = dir.join(SUMMARY);
    // A folder without a summary gets one holding the table section; any other read error is one.
    let old = match fs::read_to_string(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(e) => return Err(io(&p)(e)),
    };
    let base = match old.find("\n## Slip table") {
        Some(i) => &old[..i],
        None => old.trim_end(),
    };
    let mut s = base.trim_end().to_string();
    s.push_str("\n\n");
    s.push_str(&markdown(r));
    write_atomic(&p, s.as_bytes()).map_err(io(&p))?;
    Ok(())
}

/// designs.csv: header and rows.
fn design_csv(d: &DesignReport) -> (Vec<&str>, Vec<Vec<String>>) {
    let mut h: Vec<&str> = schema::names(&schema::DESIGNS_LEAD);
    h.extend(d.axes.iter().map(String::as_str));
    h.extend(schema::names(&schema::DESIGNS_COLUMNS));
    let rows = d
        .designs
        .iter()
        .map(|x| {
            let mut row = vec![csv_safe(&x.label)];
            row.extend(x.values.iter().map(|(_, v)| number_cell(v)));
            row.extend([
                x.feasible.to_string(),
                fmt_opt(x.f_weighted),
                fmt_opt(x.n_weighted),
                fmt_opt(x.n_worst),
                x.on_front.to_string(),
                x.chosen.to_string(),
                csv_safe(&x.failed_windows.join(";")),
                csv_safe(&x.why.join(";")),
            ]);
            row
        })
        .collect();
    (h, rows)
}

/// The design stage in a few lines (markdown-safe plain text).
fn design_lines(d: &DesignReport) -> String {
    let feasible = d.designs.iter().filter(|x| x.feasible).count();
    let mut s = format!(
        "design axes: {}; calibration per window: {}; {} designs, {} feasible, {} on the front; rule: {}\n",
        d.axes.join(", "),
        d.calibration.join(", "),
        d.designs.len(),
        feasible,
        d.designs.iter().filter(|x| x.on_front).count(),
        d.rule_text()
    );
    match d.chosen_row() {
        Some(c) => s.push_str(&format!(
            "chosen design: {} (F weighted {}, N weighted {}, N worst {})\n",
            c.label,
            f4(c.f_weighted),
            f4(c.n_weighted),
            f4(c.n_worst)
        )),
        None => s.push_str(&format!(
            "no design chosen: {}\n",
            d.note.as_deref().unwrap_or("no feasible design")
        )),
    }
    for x in d.designs.iter().filter(|x| !x.feasible) {
        s.push_str(&format!(
            "infeasible design {}: fails in {}\n",
            x.label,
            x.failed_windows
                .iter()
                .zip(&x.why)
                .map(|(k, w)| format!("{k} ({w})"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s
}

fn f1(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.1}")).unwrap_or_else(|| "–".into())
}

/// The `## Slip table` section of summary.md.
pub fn markdown(r: &TableReport) -> String {
    let mut s = format!(
        "## Slip table\n\nRule: {} ({}); objectives F = `{}`, N = `{}`; decision axes: {}.\n",
        r.rule,
        r.rule_source,
        r.objectives[0],
        r.objectives[1],
        r.decision.join(", ")
    );
    if let Some(d) = &r.design {
        s.push('\n');
        for line in design_lines(d).lines() {
            s.push_str(&format!("* {line}\n"));
        }
        s.push('\n');
    }
    if let Some(sm) = &r.smoothing {
        s.push_str(&format!(
            "Smoothing: λ = {}, s ∈ [{}, {}] rpm, Δs_max = {}; status {:?}, {} iterations, objective {}{}.\n",
            sm.settings.lambda,
            sm.settings.s_min,
            sm.settings.s_max,
            sm.settings.max_step.map_or("none".into(), |v| format!("{v} rpm")),
            sm.status,
            sm.iterations,
            sm.objective.map_or("–".into(), |v| format!("{v:.6}")),
            if sm.skipped.is_empty() {
                String::new()
            } else {
                format!("; infeasible windows left out: {}", sm.skipped.join(", "))
            }
        ));
    }
    if let Some(n) = &r.smoothing_note {
        s.push_str(&format!("Smoothing {n}.\n"));
    }
    s.push_str("\n| window | raw slip (rpm) | F | N | smoothed slip (rpm) | F interp. | N interp. | active | infeasible |\n|---|---|---|---|---|---|---|---|---|\n");
    for w in &r.windows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            w.key,
            f1(w.raw_slip_rpm),
            f4(w.raw_f),
            f4(w.raw_n),
            f1(w.smoothed_slip_rpm),
            f4(w.smoothed_f),
            f4(w.smoothed_n),
            w.active
                .as_ref()
                .map(|a| active_text(a, &r.table_axes))
                .unwrap_or_default(),
            infeasible_text(w),
        ));
    }
    s.push_str(&hv_markdown(r));
    if let Some(c) = &r.closed_loop {
        s.push_str(&crate::decide::closed_loop::markdown(c));
    }
    if let Some(n) = &r.closed_loop_note {
        s.push_str(&format!("\nClosed loop not run: {n}.\n"));
    }
    let t = &r.timings;
    s.push_str(&format!(
        "\nStages (s): read {:.3}, fronts {:.3}, smoothing {:.3}, closed loop {:.3}.\n",
        t.read_s, t.fronts_s, t.smooth_s, t.closed_loop_s
    ));
    s.push_str(&format!(
        "\nFiles: `{PARETO_CSV}` (ranks 1–2 per window), `{TABLE_CSV}`, `{TABLE_JSON}` (`sweep table`).\n"
    ));
    s
}

/// The `### Hypervolume convergence` part of the summary: per window, the hypervolume of the front
/// on coarser slip grids relative to the full grid's.
fn hv_markdown(r: &TableReport) -> String {
    let strides: Vec<usize> = HV_STRIDES
        .iter()
        .copied()
        .filter(|&k| {
            r.windows
                .iter()
                .any(|w| w.hv_convergence.iter().any(|h| h.stride == k))
        })
        .collect();
    if strides.len() < 2 {
        return String::new();
    }
    let mut s = String::from(
        "\n### Hypervolume convergence\n\nHypervolume of each window's front against the grid's reference \
         point (`[objectives] reference`) or, without one, the window's nadir (worst F, worst N), when only every k-th swept slip is simulated, relative to the full grid \
         (in brackets: slips kept / points on the front).\n\n| window | HV (full grid) |",
    );
    for k in &strides[1..] {
        s.push_str(&format!(" stride {k} |"));
    }
    s.push_str(&format!(
        "\n|---|---|{}\n",
        "---|".repeat(strides.len() - 1)
    ));
    for w in &r.windows {
        let Some(full) = w.hv_convergence.first() else {
            continue;
        };
        s.push_str(&format!(
            "| {} | {:.4e} ({}/{}) |",
            w.key, full.hypervolume, full.slips, full.front_points
        ));
        for k in &strides[1..] {
            match w.hv_convergence.iter().find(|h| h.stride == *k) {
                Some(h) => s.push_str(&format!(
                    " {:.4} ({}/{}) |",
                    h.ratio, h.slips, h.front_points
                )),
                None => s.push_str(" – |"),
            }
        }
        s.push('\n');
    }
    s
}

/// A short plain-text table for stdout.
pub fn text(r: &TableReport) -> String {
    let mut s = String::new();
    if let Some(shard) = &r.partial_shard {
        s.push_str(&format!(
            "warning: {} is shard {shard} of its study (--allow-partial): this table is of part of the grid, not of the study\n",
            r.dir.display()
        ));
    }
    s.push_str(&format!("rule: {} ({})\n", r.rule, r.rule_source));
    if let Some(d) = &r.design {
        s.push_str(&design_lines(d));
    }
    if let Some(sm) = &r.smoothing {
        s.push_str(&format!(
            "smoothing: lambda {}, [{}, {}] rpm, max step {}: {:?}, {} iterations, objective {}\n",
            sm.settings.lambda,
            sm.settings.s_min,
            sm.settings.s_max,
            sm.settings
                .max_step
                .map_or("none".into(), |v| v.to_string()),
            sm.status,
            sm.iterations,
            sm.objective.map_or("–".into(), |v| format!("{v:.6}"))
        ));
    }
    if let Some(n) = &r.smoothing_note {
        s.push_str(&format!("smoothing {n}\n"));
    }
    s.push_str(&format!(
        "{:<28} {:>6} {:>9} {:>9} {:>8} {:>9} {:>9}  {}\n",
        "window", "slip", "F", "N", "smooth", "F~", "N~", "active / infeasible"
    ));
    for w in &r.windows {
        let note = match (&w.infeasible, &w.active) {
            (Some(_), _) => format!("INFEASIBLE: {}", infeasible_text(w)),
            (None, Some(a)) => active_text(a, &r.table_axes),
            _ => String::new(),
        };
        s.push_str(&format!(
            "{:<28} {:>6} {:>9} {:>9} {:>8} {:>9} {:>9}  {}\n",
            w.key,
            f1(w.raw_slip_rpm),
            f4(w.raw_f),
            f4(w.raw_n),
            f1(w.smoothed_slip_rpm),
            f4(w.smoothed_f),
            f4(w.smoothed_n),
            note
        ));
    }
    if let Some(c) = &r.closed_loop {
        for x in &c.resimulated {
            s.push_str(&format!(
                "re-simulated {:<28} slip {:>5.1}: F {} (interp. {}), N {} (interp. {}){}\n",
                x.key,
                x.slip_rpm,
                f4(x.f_sim),
                f4(x.f_interp),
                f4(x.n_sim),
                f4(x.n_interp),
                x.error
                    .as_deref()
                    .map(|e| format!("  {e}"))
                    .unwrap_or_default()
            ));
        }
        s.push_str(&format!("closed-loop ramp, {}:\n", c.means_phrase()));
        for v in &c.variants {
            s.push_str(&format!(
                "  {:<15} F {}  N {}  {}\n",
                v.name,
                f4(v.f_mean),
                f4(v.n_mean),
                v.error.as_deref().unwrap_or(&v.status)
            ));
        }
    }
    if let Some(n) = &r.closed_loop_note {
        s.push_str(&format!("closed loop not run: {n}\n"));
    }
    let t = &r.timings;
    s.push_str(&format!(
        "stages (s): read {:.3}, fronts {:.3}, smoothing {:.3}, closed loop {:.3}, write {:.3}\n",
        t.read_s, t.fronts_s, t.smooth_s, t.closed_loop_s, t.write_s
    ));
    s.push_str(&format!(
        "wrote {}/{{{}}}\n",
        r.dir.display(),
        r.files.join(",")
    ));
    s
}

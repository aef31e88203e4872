//! `sweep converter fit`: the Hrovat–Tobler geometry fitted to a converter's data sheet (a K/TR
//! table, [`sheet`]) by bounded Levenberg–Marquardt ([`lm`]) on the very steady characteristic
//! `sweep characteristic` prints ([`characteristic`]); the result as a parameter file ([`output`]).
//!
//! **Residuals.** For each row i of the sheet, two relative residuals, so that TR and K count
//! alike whatever their magnitudes: `(TR_model,i − TR_i)/TR_i` and `(K_model,i − K_i)/K_i`.
//!
//! **Which parameters a K/TR table identifies.** The steady characteristic (docs/model.md §2.2)
//! depends on ρ, R_p, R_t, R_s, A, the six blade angles, the shock-loss coefficients C and the
//! friction factor f, and on nothing else (S_i, L_f and the inertias only enter the mass matrix).
//! Three exact symmetries of the steady equations leave some of them unidentifiable:
//!
//! * the torques are proportional to ρ·A (the flow equation is written in v = Q/A and does not
//!   contain either): only their product sets the capacity K, so ρ is held (a fluid property);
//! * scaling R_p, R_t, R_s by λ together with v by λ scales every velocity by λ and leaves TR
//!   unchanged while K goes with λ³·A: only the radius ratios and the product R_p³A are seen, so
//!   R_p is held (the converter's size, which a data sheet states by its diameter) and R_t, R_s,
//!   A are fitted;
//! * dividing every tan α by κ while multiplying v by κ leaves every velocity and incidence
//!   unchanged but the friction term f v²: with f held (thesis range 0.2–0.3) the angles are
//!   determined.
//!
//! * the six blade angles enter only through the moment-of-momentum differences and the three
//!   incidences, and a K/TR table determines three of them. On the shipped table
//!   (`maps/converter-advisor.csv`), with each parameter measured on the scale of its box, the
//!   Jacobian of the relative residuals at the defaults has a smallest singular value of 1.7e-2 of
//!   the largest for the fitted set (R_t, R_s, A, the pump and turbine exit angles α_p, α_t and
//!   the pump inlet angle α_pi); adding the stator exit angle α_s makes it 4.6e-8 (a direction
//!   the table does not see at all), the turbine inlet angle α_ti 2.4e-4 (a 0.3 % rounding of the
//!   table would move it by tens of degrees). The other angles are held;
//! * the shock-loss coefficients C_p, C_t, C_s scale incidence terms whose zeros the inlet angles
//!   place: adding C_t makes the ratio 5.9e-4, so C is held at the thesis's 1.
//!
//! [`FREE`] is the fitted set, with its bounds; [`HELD`] says why each other one is held. The
//! test `fitted_set_is_well_conditioned_and_a_larger_one_is_not` checks the conditioning claim.

pub mod lm;
pub mod output;
pub mod sheet;

use crate::error::ParamError;
use crate::model::converter::{characteristic, coupling_point, CharacteristicPoint, Converter};
use crate::model::params::{ConverterParams, DrivelineParams};
use crate::results::ResultsError;

pub use sheet::{DataSheet, SheetPoint, MIN_POINTS, SHEET_COLUMNS};

/// The pump speed the characteristic is evaluated at, rpm. The model is homogeneous (torques
/// scale with speed²), so K and TR do not depend on it; 1000 rpm is `sweep characteristic`'s
/// default.
pub const PUMP_RPM: f64 = 1000.0;

/// Most Levenberg–Marquardt iterations.
pub const MAX_ITERATIONS: usize = 200;

/// One fitted parameter: its path, how it is read and written, and its box.
pub struct FreeParam {
    /// Dotted path as `[base]` spells it (`converter.exit_angle_deg.1` for an array element).
    pub path: &'static str,
    pub get: fn(&ConverterParams) -> f64,
    pub set: fn(&mut ConverterParams, f64),
    /// Bounds, given the held parameters (the radii are bounded relative to R_p).
    pub bounds: fn(&ConverterParams) -> (f64, f64),
    /// Why these bounds.
    pub why: &'static str,
}

const ANGLE_BOUNDS: fn(&ConverterParams) -> (f64, f64) = |_| (-80.0, 80.0);
const ANGLE_WHY: &str = "blade angles beyond ±80° are not built";
const RADIUS_BOUNDS: fn(&ConverterParams) -> (f64, f64) = |c| (0.25 * c.r_pump, c.r_pump);
const RADIUS_WHY: &str = "inside the pump exit radius, above a quarter of it";

/// The fitted parameters (see the module documentation for why these and not the others).
pub const FREE: [FreeParam; 6] = [
    FreeParam {
        path: "converter.r_turbine",
        get: |c| c.r_turbine,
        set: |c, x| c.r_turbine = x,
        bounds: RADIUS_BOUNDS,
        why: RADIUS_WHY,
    },
    FreeParam {
        path: "converter.r_stator",
        get: |c| c.r_stator,
        set: |c, x| c.r_stator = x,
        bounds: RADIUS_BOUNDS,
        why: RADIUS_WHY,
    },
    FreeParam {
        path: "converter.flow_area",
        get: |c| c.flow_area,
        set: |c, x| c.flow_area = x,
        bounds: |c| (0.2 * c.r_pump * c.r_pump, 3.0 * c.r_pump * c.r_pump),
        why: "0.2–3 R_p², the torus cross-sections of built converters",
    },
    FreeParam {
        path: "converter.exit_angle_deg.0",
        get: |c| c.exit_angle_deg[0],
        set: |c, x| c.exit_angle_deg[0] = x,
        bounds: ANGLE_BOUNDS,
        why: ANGLE_WHY,
    },
    FreeParam {
        path: "converter.exit_angle_deg.1",
        get: |c| c.exit_angle_deg[1],
        set: |c, x| c.exit_angle_deg[1] = x,
        bounds: ANGLE_BOUNDS,
        why: ANGLE_WHY,
    },
    FreeParam {
        path: "converter.inlet_angle_deg.0",
        get: |c| c.inlet_angle_deg[0],
        set: |c, x| c.inlet_angle_deg[0] = x,
        bounds: ANGLE_BOUNDS,
        why: ANGLE_WHY,
    },
];

/// The parameters of the steady characteristic held during the fit, and why (written into the
/// report and the parameter file). S_i, L_f and the inertias do not enter the characteristic.
pub const HELD: [(&str, &str); 7] = [
    (
        "converter.density",
        "torques scale with ρ·A, only the product is seen: A is fitted",
    ),
    (
        "converter.r_pump",
        "the size: R_p³·A is what is seen, so R_p is held and A fitted",
    ),
    (
        "converter.exit_angle_deg.2",
        "not determined beside α_p, α_t, α_pi (stator exit α_s)",
    ),
    (
        "converter.inlet_angle_deg.1",
        "not determined beside α_p, α_t, α_pi (turbine inlet α_ti)",
    ),
    (
        "converter.inlet_angle_deg.2",
        "not determined beside α_p, α_t, α_pi (stator inlet α_si)",
    ),
    (
        "converter.shock_loss",
        "trades off with the inlet angles; thesis 1",
    ),
    (
        "converter.friction_factor",
        "trades off with the scale of every tan α; thesis 0.2–0.3",
    ),
];

/// A fit that could not be made or left the valid region.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error(transparent)]
    Sheet(#[from] ResultsError),
    #[error("the start parameters have no steady state at some speed ratio of the sheet (speed ratio {speed_ratio})")]
    NoStart { speed_ratio: f64 },
    #[error("the fitted parameters leave the valid region: {0}")]
    Invalid(ParamError),
}

/// One row of the sheet beside the fitted model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointFit {
    pub sheet: SheetPoint,
    pub model: CharacteristicPoint,
}

impl PointFit {
    /// `100·(K_model − K)/K`.
    pub fn k_error_pct(&self) -> f64 {
        100.0 * (self.model.capacity_factor / self.sheet.capacity_factor - 1.0)
    }
    /// `100·(TR_model − TR)/TR`.
    pub fn tr_error_pct(&self) -> f64 {
        100.0 * (self.model.torque_ratio / self.sheet.torque_ratio - 1.0)
    }
    /// `TR_model − TR`.
    pub fn tr_error(&self) -> f64 {
        self.model.torque_ratio - self.sheet.torque_ratio
    }
}

/// A fitted parameter's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedValue {
    pub path: &'static str,
    pub start: f64,
    pub value: f64,
    pub lo: f64,
    pub hi: f64,
    /// Within 1e-6 of the box's width from a bound.
    pub at_bound: bool,
}

/// The outcome of a fit.
#[derive(Clone, Debug)]
pub struct Fit {
    /// The start with the fitted values set.
    pub params: ConverterParams,
    pub values: Vec<FittedValue>,
    pub points: Vec<PointFit>,
    /// The fitted model at speed ratio 0.
    pub stall: CharacteristicPoint,
    /// Where the fitted model's torque ratio falls to 1 ([`coupling_speed_ratio`]).
    pub coupling: Option<f64>,
    /// `√(mean of the squared relative residuals)`, of TR and of K.
    pub rms_tr: f64,
    pub rms_k: f64,
    pub iterations: usize,
    pub stop: lm::Stop,
}

impl Fit {
    /// The row with the largest |TR error| and the one with the largest |K error| among the rows
    /// at or below speed ratio `up_to`.
    pub fn worst(&self, up_to: f64) -> (Option<&PointFit>, Option<&PointFit>) {
        let rows = || self.points.iter().filter(|p| p.sheet.speed_ratio <= up_to);
        let by = |f: fn(&PointFit) -> f64| rows().max_by(|a, b| f(a).abs().total_cmp(&f(b).abs()));
        (by(PointFit::tr_error), by(PointFit::k_error_pct))
    }
}

/// The model's characteristic at the sheet's speed ratios, `None` where it has no steady state
/// or no pump torque (exactly at a free stator's zero-torque limit).
fn model_points(c: &ConverterParams, sheet: &DataSheet) -> Vec<Option<CharacteristicPoint>> {
    let srs: Vec<f64> = sheet.points.iter().map(|p| p.speed_ratio).collect();
    characteristic(&Converter::from_params(c), PUMP_RPM, &srs)
        .into_iter()
        .map(|p| p.filter(|p| p.pump_torque > 0.0 && p.capacity_factor.is_finite()))
        .collect()
}

/// The relative residuals `[(TR_m − TR)/TR, (K_m − K)/K]` per row, or `None` where the model has
/// no answer.
fn residuals(c: &ConverterParams, sheet: &DataSheet) -> Option<Vec<f64>> {
    let mut r = Vec::with_capacity(2 * sheet.points.len());
    for (s, m) in sheet.points.iter().zip(model_points(c, sheet)) {
        let m = m?;
        r.push(m.torque_ratio / s.torque_ratio - 1.0);
        r.push(m.capacity_factor / s.capacity_factor - 1.0);
    }
    Some(r)
}

/// The speed ratio at which the fitted model's stator starts to freewheel, which is where the torque
/// ratio falls to 1 (a free stator carries no torque): [`coupling_point`] at the fit's pump speed.
pub fn coupling_speed_ratio(conv: &Converter<f64>) -> Option<f64> {
    coupling_point(conv, PUMP_RPM)
}

fn with_values(start: &ConverterParams, x: &[f64]) -> ConverterParams {
    let mut c = start.clone();
    for (f, &v) in FREE.iter().zip(x) {
        (f.set)(&mut c, v);
    }
    c
}

/// Fits [`FREE`] to the sheet from `start` (its held parameters are kept), then checks the result
/// with [`DrivelineParams::validate`] (the other components at their defaults).
pub fn fit(sheet: &DataSheet, start: &ConverterParams) -> Result<Fit, FitError> {
    if let Some(i) = model_points(start, sheet).iter().position(Option::is_none) {
        return Err(FitError::NoStart {
            speed_ratio: sheet.points[i].speed_ratio,
        });
    }
    let x0: Vec<f64> = FREE.iter().map(|f| (f.get)(start)).collect();
    let (lo, hi): (Vec<f64>, Vec<f64>) = FREE.iter().map(|f| (f.bounds)(start)).unzip();
    let m = lm::minimise(
        |x| residuals(&with_values(start, x), sheet),
        &x0,
        &lo,
        &hi,
        MAX_ITERATIONS,
    )
    .ok_or(FitError::NoStart {
        speed_ratio: sheet.points[0].speed_ratio,
    })?;
    let params = with_values(start, &m.x);
    let all = DrivelineParams {
        converter: params.clone(),
        ..DrivelineParams::default()
    };
    all.validate().map_err(FitError::Invalid)?;
    let values = FREE
        .iter()
        .enumerate()
        .map(|(i, f)| FittedValue {
            path: f.path,
            start: x0[i],
            value: m.x[i],
            lo: lo[i],
            hi: hi[i],
            at_bound: (m.x[i] - lo[i]).min(hi[i] - m.x[i]) <= 1e-6 * (hi[i] - lo[i]),
        })
        .collect();
    let points: Vec<PointFit> = sheet
        .points
        .iter()
        .zip(model_points(&params, sheet))
        .map(|(s, p)| PointFit {
            sheet: *s,
            model: p.expect("the minimiser only accepts points with an answer"),
        })
        .collect();
    let conv = Converter::from_params(&params);
    let stall =
        characteristic(&conv, PUMP_RPM, &[0.0])[0].ok_or(FitError::NoStart { speed_ratio: 0.0 })?;
    let rms = |f: fn(&PointFit) -> f64| {
        (points.iter().map(|p| (f(p) / 100.0).powi(2)).sum::<f64>() / points.len() as f64).sqrt()
    };
    Ok(Fit {
        values,
        stall,
        coupling: coupling_speed_ratio(&conv),
        rms_tr: rms(PointFit::tr_error_pct),
        rms_k: rms(PointFit::k_error_pct),
        points,
        params,
        iterations: m.iterations,
        stop: m.stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    type Move = Box<dyn Fn(&mut ConverterParams, f64)>;

    /// The smallest over the largest singular value of the relative-residual Jacobian on the
    /// shipped table, at the defaults, for the fitted set plus `extra` (central differences).
    fn conditioning(extra: &[fn(&mut ConverterParams, f64)]) -> f64 {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/converter-advisor.csv");
        let sheet = DataSheet::read(&path).unwrap();
        let start = ConverterParams::default();
        let mut moves: Vec<Move> = FREE
            .iter()
            .map(|f| {
                let (lo, hi) = (f.bounds)(&start);
                let (get, set) = (f.get, f.set);
                Box::new(move |c: &mut ConverterParams, h: f64| set(c, get(c) + h * (hi - lo)))
                    as Move
            })
            .collect();
        for &e in extra {
            moves.push(Box::new(e));
        }
        let m = 2 * sheet.points.len();
        let h = 1e-6;
        let jac = nalgebra::DMatrix::from_fn(m, moves.len(), |i, j| {
            let at = |s: f64| {
                let mut c = start.clone();
                moves[j](&mut c, s);
                residuals(&c, &sheet).unwrap()[i]
            };
            (at(h) - at(-h)) / (2.0 * h)
        });
        let sv = jac.svd(false, false).singular_values;
        sv.min() / sv.max()
    }

    #[test]
    fn fitted_set_is_well_conditioned_and_a_larger_one_is_not() {
        // Moves on the scale of the box, as the minimiser sees them (160° for an angle).
        let fitted = conditioning(&[]);
        assert!(fitted > 5e-3, "fitted set: {fitted:e}");
        let stator_exit: fn(&mut ConverterParams, f64) = |c, h| c.exit_angle_deg[2] += 160.0 * h;
        let turbine_inlet: fn(&mut ConverterParams, f64) = |c, h| c.inlet_angle_deg[1] += 160.0 * h;
        let shock: fn(&mut ConverterParams, f64) = |c, h| c.shock_loss[1] += h;
        for (name, extra) in [
            ("α_s", stator_exit),
            ("α_ti", turbine_inlet),
            ("C_t", shock),
        ] {
            let with = conditioning(&[extra]);
            assert!(with < fitted / 10.0, "with {name}: {with:e} vs {fitted:e}");
        }
    }
}

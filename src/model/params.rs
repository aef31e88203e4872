//! Readable driveline parameters: the defaults of MODEL.md section 8, in the units an engineer types.
//!
//! This is the *spec* side of the model: a serde tree that mirrors what a grid file may override,
//! addressed by dotted paths (`damper.phi1_deg`, `controller.slip_rpm`, `transmission.stages.1.stiffness`).
//! Fields are SI unless their name carries a unit suffix (`_deg`, `_rpm`, `_nm_per_deg`); those are the
//! only places where degrees and rpm enter, and [`crate::model::plant::Plant::compile`] converts them once.
//!
//! Every field's doc gives unit, default and source (E estimate, C fitted, T thesis, L literature; the
//! letters of MODEL.md section 8).

use serde::{Deserialize, Serialize};

use crate::error::ParamError;

/// Everything that defines one driveline instance (plant, controller, governor and operating point).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrivelineParams {
    pub engine: EngineParams,
    pub converter: ConverterParams,
    pub clutch: ClutchParams,
    pub damper: DamperParams,
    pub transmission: TransmissionParams,
    pub side_shafts: SideShaftParams,
    pub wheels: WheelParams,
    pub vehicle: VehicleParams,
    pub controller: ControllerParams,
    pub governor: GovernorParams,
    pub operating: OperatingPoint,
    pub metrics: MetricParams,
}

impl Default for DrivelineParams {
    fn default() -> Self {
        Self {
            engine: EngineParams::default(),
            converter: ConverterParams::default(),
            clutch: ClutchParams::default(),
            damper: DamperParams::default(),
            transmission: TransmissionParams::default(),
            side_shafts: SideShaftParams::default(),
            wheels: WheelParams::default(),
            vehicle: VehicleParams::default(),
            controller: ControllerParams::default(),
            governor: GovernorParams::default(),
            operating: OperatingPoint::default(),
            metrics: MetricParams::default(),
        }
    }
}

/// Engine: crank + front cover + pump are one rigid rotor (MODEL 2.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineParams {
    /// Engine (crank) inertia J_e, kg m². Default 0.15 (E, 2.0 L turbo I4).
    pub inertia: f64,
    /// Speeds of the full-load curve, rpm, strictly increasing. Default: MODEL 8 (E/L, Saab 2.0T).
    pub wot_speed_rpm: Vec<f64>,
    /// Full-load (wide-open-throttle) torque at `wot_speed_rpm`, N m. Default: MODEL 8.
    pub wot_torque: Vec<f64>,
    /// Relative amplitudes a_2, a_4, a_6 of the combustion orders 2, 4, 6. Default 2.3, 0.85, 0.27 (C).
    pub order_amplitude: [f64; 3],
    /// Phases ψ_2, ψ_4, ψ_6 of the orders, degrees. Default 6, 35, 74 (C).
    pub order_phase_deg: [f64; 3],
    /// Friction torque T_f, N m (scales the gas-torque pulsation with T_m + T_f). Default 20 (E).
    pub friction_torque: f64,
    /// Oscillating-mass term J_osc = 2 m_osc r², kg m². Default 2.0e-3 (E).
    pub oscillating_inertia: f64,
}

impl Default for EngineParams {
    fn default() -> Self {
        Self {
            inertia: 0.15,
            wot_speed_rpm: vec![
                800.0, 1000.0, 1250.0, 1500.0, 1750.0, 2000.0, 2250.0, 2500.0, 4000.0, 4500.0,
                5000.0, 5500.0, 6000.0,
            ],
            wot_torque: vec![
                140.0, 160.0, 185.0, 210.0, 240.0, 265.0, 285.0, 300.0, 300.0, 290.0, 280.0, 267.0,
                235.0,
            ],
            order_amplitude: [2.3, 0.85, 0.27],
            order_phase_deg: [6.0, 35.0, 74.0],
            friction_torque: 20.0,
            oscillating_inertia: 2.0e-3,
        }
    }
}

/// Hrovat–Tobler torque converter geometry and inertias (MODEL 2.2, fitted values of section 8).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConverterParams {
    /// Fluid density ρ, kg/m³. Default 850 (E, hot ATF).
    pub density: f64,
    /// Mean exit radius of the pump R_p, m. Default 0.105 (C).
    pub r_pump: f64,
    /// Mean exit radius of the turbine R_t, m. Default 0.05569 (C).
    pub r_turbine: f64,
    /// Mean exit radius of the stator R_s, m. Default 0.0550 (C).
    pub r_stator: f64,
    /// Flow area A perpendicular to the torus flow, m². Default 0.013886 (C).
    pub flow_area: f64,
    /// Fluid path length L_f around the torus, m. Default 0.15 (C).
    pub path_length: f64,
    /// Exit blade angles α_p, α_t, α_s, degrees. Default −22.35, −69.44, +21.64 (C).
    pub exit_angle_deg: [f64; 3],
    /// Inlet blade angles α_pi, α_ti, α_si, degrees. Default −70.0, +70.0, −49.18 (C).
    pub inlet_angle_deg: [f64; 3],
    /// Blade-shape integrals S_p, S_t, S_s = ∫ r tan α dl, m². Default −5.227e-3, 9.764e-4, −4.754e-4 (C).
    pub shape: [f64; 3],
    /// Shock-loss coefficients C_p, C_t, C_s. Default 1, 1, 1 (T).
    pub shock_loss: [f64; 3],
    /// Fluid friction factor f. Default 0.25 (T: 0.2–0.3).
    pub friction_factor: f64,
    /// Pump inertia I_p (with fluid), kg m². Joins the engine rotor. Default 0.0847 (E).
    pub i_pump: f64,
    /// Turbine inertia I_t (with fluid), kg m². Joins the turbine hub rotor. Default 0.0347 (E).
    pub i_turbine: f64,
    /// Stator inertia I_s (with fluid), kg m². Default 0.0041 (E).
    pub i_stator: f64,
}

impl Default for ConverterParams {
    fn default() -> Self {
        Self {
            density: 850.0,
            r_pump: 0.105,
            r_turbine: 0.05569,
            r_stator: 0.0550,
            flow_area: 0.013886,
            path_length: 0.15,
            exit_angle_deg: [-22.35, -69.44, 21.64],
            inlet_angle_deg: [-70.0, 70.0, -49.18],
            shape: [-5.227e-3, 9.764e-4, -4.754e-4],
            shock_loss: [1.0, 1.0, 1.0],
            friction_factor: 0.25,
            i_pump: 0.0847,
            i_turbine: 0.0347,
            i_stator: 0.0041,
        }
    }
}

/// Lock-up clutch (MODEL 2.4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClutchParams {
    /// Friction capacity T_lu,max at u = 1, N m. Default 400 (E).
    pub capacity: f64,
    /// Slip speed dV of the tanh friction law, rpm (96 % of capacity at 1 dV). Default 1 (T, eq. 2.1).
    pub dv_rpm: f64,
    /// Clutch plate inertia J_c, kg m². Default 0.012 (E).
    pub plate_inertia: f64,
    /// Friction law: `karnopp` (tanh slip law plus stick mode, MODEL 2.4) or `tanh` (the bare thesis
    /// law eq. 2.1, no stick mode: stiff near zero slip, needs dt ≈ 2e-6 s; kept as a reference).
    pub friction_law: FrictionLaw,
}

/// Lock-up clutch friction law (MODEL 2.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionLaw {
    Karnopp,
    Tanh,
}

impl Default for ClutchParams {
    fn default() -> Self {
        Self {
            capacity: 400.0,
            dv_rpm: 1.0,
            plate_inertia: 0.012,
            friction_law: FrictionLaw::Karnopp,
        }
    }
}

/// Two-stage TCC damper with elastic end-stops (MODEL 2.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DamperParams {
    /// Stage-1 stiffness k_1, N m/deg. Default 15 (E).
    pub k1_nm_per_deg: f64,
    /// Twist at which stage 2 engages, φ_1, degrees. Default 15.5 (T).
    pub phi1_deg: f64,
    /// Additional stage-2 stiffness k_2, N m/deg. Default 60 (E).
    pub k2_nm_per_deg: f64,
    /// Twist of the hard end-stop φ_2, degrees. Default 16.9 (T).
    pub phi2_deg: f64,
    /// Hard-stop contact stiffness k_stop, N m/deg. Default 1e4 (E).
    pub k_stop_nm_per_deg: f64,
    /// Stage-1 viscous damping c_1, N m s/rad. Default 1 (E).
    pub c1: f64,
    /// Stage-2 contact damping c_2, N m s/rad. Default 1 (E).
    pub c2: f64,
    /// Hard-stop contact damping c_stop, N m s/rad. Default 5 (E).
    pub c_stop: f64,
    /// Penetration p_95 at which contact damping reaches 95 %, degrees. Default 0.2 (E, MCCL0A style).
    pub p95_deg: f64,
}

impl Default for DamperParams {
    fn default() -> Self {
        Self {
            k1_nm_per_deg: 15.0,
            phi1_deg: 15.5,
            k2_nm_per_deg: 60.0,
            phi2_deg: 16.9,
            k_stop_nm_per_deg: 1.0e4,
            c1: 1.0,
            c2: 1.0,
            c_stop: 5.0,
            p95_deg: 0.2,
        }
    }
}

/// One connection of the transmission chain and the rotor at its output (MODEL 2.6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainStage {
    /// A name for reports (e.g. "input_shaft").
    pub name: String,
    /// Torsional stiffness k referred to the output side, N m/rad.
    pub stiffness: f64,
    /// Viscous damping c referred to the output side, N m s/rad (acts only in contact).
    pub damping: f64,
    /// Speed ratio i = ω_in/ω_out (use positive ratios; planetary sign flips do not matter).
    pub ratio: f64,
    /// Total free play b on the output side, degrees (0 = none).
    pub backlash_deg: f64,
    /// A rigid connection (k = ∞): its output rotor is merged into the input rotor before integration.
    pub rigid: bool,
    /// Inertia of the rotor at the output of this connection, kg m².
    pub output_inertia: f64,
}

impl Default for ChainStage {
    fn default() -> Self {
        Self {
            name: String::new(),
            stiffness: 1.0e4,
            damping: 1.0,
            ratio: 1.0,
            backlash_deg: 0.0,
            rigid: false,
            output_inertia: 0.01,
        }
    }
}

/// Transmission: turbine hub group `J_0 = I_t + J_in`, then a chain of stages. The output rotor of the
/// last stage is the differential, where the side shafts start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransmissionParams {
    /// Transmission input inertia J_in (joins the turbine hub), kg m². Default 0.02 (E).
    pub input_inertia: f64,
    /// The chain. Default: input shaft (1.5e4 N m/rad, 0.5 N m s/rad) to the gearset (0.02 kg m²), then
    /// mesh + final drive (2.0e6 N m/rad, 5 N m s/rad, i = 0.859 × 3.2 = 2.749) to the differential
    /// (0.06 kg m²). All E but the ratio (T). This reduced chain keeps every mode below ~1.1 kHz.
    pub stages: Vec<ChainStage>,
}

impl Default for TransmissionParams {
    fn default() -> Self {
        Self {
            input_inertia: 0.02,
            stages: vec![
                ChainStage {
                    name: "input_shaft".into(),
                    stiffness: 1.5e4,
                    damping: 0.5,
                    ratio: 1.0,
                    backlash_deg: 0.0,
                    rigid: false,
                    output_inertia: 0.02,
                },
                ChainStage {
                    name: "mesh_final_drive".into(),
                    stiffness: 2.0e6,
                    damping: 5.0,
                    ratio: 2.749,
                    backlash_deg: 0.0,
                    rigid: false,
                    output_inertia: 0.06,
                },
            ],
        }
    }
}

/// Side shafts: two equal shafts carry equal torque; modelled as one of 2k, 2c (MODEL 2.7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SideShaftParams {
    /// Stiffness of each shaft k_ss, N m/rad. Default 8000 (E).
    pub stiffness_each: f64,
    /// Damping of each shaft c_ss, N m s/rad. Default 5 (E).
    pub damping_each: f64,
    /// Total free play b_ss, degrees. Default 0 (E).
    pub backlash_deg: f64,
}

impl Default for SideShaftParams {
    fn default() -> Self {
        Self {
            stiffness_each: 8000.0,
            damping_each: 5.0,
            backlash_deg: 0.0,
        }
    }
}

/// Wheels (MODEL 2.7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelParams {
    /// Inertia of each driven wheel J_w, kg m² (the rim rotor is 2 J_w). Default 0.9 (E).
    pub inertia_each: f64,
    /// Rolling radius r_w, m. Default 0.31 (E).
    pub radius: f64,
}

impl Default for WheelParams {
    fn default() -> Self {
        Self {
            inertia_each: 0.9,
            radius: 0.31,
        }
    }
}

/// Vehicle and road load (MODEL 2.7, thesis eq. 1.6–1.10).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Vehicle mass m, kg. Default 1500 (E/L).
    pub mass: f64,
    /// Drag coefficient c_d. Default 0.29 (E/L).
    pub drag_coefficient: f64,
    /// Frontal area A_f, m². Default 2.2 (E/L).
    pub frontal_area: f64,
    /// Air density ρ_a, kg/m³. Default 1.2 (L).
    pub air_density: f64,
    /// Rolling-resistance coefficient f_r0. Default 0.011 (L).
    pub rolling_f0: f64,
    /// Speed-proportional rolling resistance f_r1, s/m. Default 0 (L).
    pub rolling_f1: f64,
    /// Longitudinal slip stiffness of each driven tyre C_x, N per unit slip. Default 8e4 (L, ≈ 18 F_z).
    pub tyre_slip_stiffness_each: f64,
    /// Rigid tyres: rim and vehicle are one rotor (thesis eq. 1.10). Default false.
    pub rigid_tyres: bool,
    /// Gravitational acceleration g, m/s². Default 9.81.
    pub gravity: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass: 1500.0,
            drag_coefficient: 0.29,
            frontal_area: 2.2,
            air_density: 1.2,
            rolling_f0: 0.011,
            rolling_f1: 0.0,
            tyre_slip_stiffness_each: 8.0e4,
            rigid_tyres: false,
            gravity: 9.81,
        }
    }
}

/// How the lock-up clutch command u is produced (MODEL 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// `u = sat(k_ff T_m/T_lu,max + x_I + K_P e)`, `ẋ_I = K_I e`, error in rpm (MODEL 3 default law).
    Default,
    /// The thesis's law with the sign corrected: normalised error `e = s̄/s_req − 1`, no feed-forward.
    Thesis,
    /// A constant command `u = command` (0 = open clutch, 1 = fully applied); no slip feedback.
    Fixed,
}

/// ECCC slip controller (MODEL 3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// The law. Default `default`.
    pub law: ControlLaw,
    /// Slip setpoint s_req, rpm. 0 = fully locked (controller off, u = 1, thesis 5.1). Default 0.
    pub slip_rpm: f64,
    /// Torque feed-forward gain k_ff. Default 1 for the default law, 0 for the thesis law.
    pub k_ff: Option<f64>,
    /// Proportional gain K_P: 1/rpm for the default law (default 0), 1 for the thesis law (default 1).
    pub kp: Option<f64>,
    /// Integral gain K_I: 1/(rpm s) for the default law (default 0.015), 1/s for the thesis law (default 0.5).
    pub ki: Option<f64>,
    /// Time constant τ_f of the first-order filters on pump and turbine speed, s. Default 0.01 (T "mean blocks").
    pub filter_tau: f64,
    /// Command for the `fixed` law, in [0, 1]. Default 1.
    pub command: f64,
    /// Slip look-up table (issue 5, the thesis's end product): engine speeds, rpm, strictly increasing.
    /// When given, the setpoint is `s_req = table(n̄)`, linear between points and held at the ends, with
    /// n̄ the governor's mean engine speed (two lags of τ_g, so the firing ripple does not modulate the
    /// setpoint), and `slip_rpm` is unused. Empty (the default): the constant `slip_rpm`.
    pub table_speed_rpm: Vec<f64>,
    /// Slip setpoints at `table_speed_rpm`, rpm (as many entries).
    pub table_slip_rpm: Vec<f64>,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            law: ControlLaw::Default,
            slip_rpm: 0.0,
            k_ff: None,
            kp: None,
            ki: None,
            filter_tau: 0.01,
            command: 1.0,
            table_speed_rpm: Vec::new(),
            table_slip_rpm: Vec::new(),
        }
    }
}

impl ControllerParams {
    /// Gains `(k_ff, K_P, K_I)` with the law's defaults filled in.
    pub fn resolved_gains(&self) -> (f64, f64, f64) {
        let (ff, kp, ki) = match self.law {
            ControlLaw::Default => (1.0, 0.0, 0.015),
            ControlLaw::Thesis => (0.0, 1.0, 0.5),
            ControlLaw::Fixed => (0.0, 0.0, 0.0),
        };
        (
            self.k_ff.unwrap_or(ff),
            self.kp.unwrap_or(kp),
            self.ki.unwrap_or(ki),
        )
    }
}

/// Slow mean-speed governor that sets the engine's mean torque (MODEL 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GovernorParams {
    /// Proportional gain K_g,P, N m s/rad. Default 5 (checked: 25 removes the shuffle damping).
    pub kp: f64,
    /// Integral gain K_g,I, N m/rad. Default 1.5.
    pub ki: f64,
    /// Time constant τ_g of each of the two speed lags, s. Default 0.1 (20 ms forces stick–slip).
    pub tau: f64,
}

impl Default for GovernorParams {
    fn default() -> Self {
        Self {
            kp: 5.0,
            ki: 1.5,
            tau: 0.1,
        }
    }
}

/// How the road load of the `steady` scenario is given (MODEL 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadSpec {
    /// The grade is solved so that the engine's mean torque at equilibrium is `torque`.
    Torque,
    /// The grade `grade_sin` = sin χ is given.
    Grade,
}

/// Operating point of the `steady` scenario (the ramp uses only `grade_sin` and starts at its own speed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatingPoint {
    /// Mean engine speed n, rpm. Default 1250 (thesis chapter 6).
    pub speed_rpm: f64,
    /// Whether `torque` or `grade_sin` defines the load. Default `torque`.
    pub load: LoadSpec,
    /// Target mean engine torque T_m at equilibrium, N m (with `load = "torque"`). Default 150.
    pub torque: f64,
    /// Road grade sin χ (with `load = "grade"`; the ramp always uses it). Default 0.
    pub grade_sin: f64,
}

impl Default for OperatingPoint {
    fn default() -> Self {
        Self {
            speed_rpm: 1250.0,
            load: LoadSpec::Torque,
            torque: 150.0,
            grade_sin: 0.0,
        }
    }
}

/// Constants used only by the metrics (MODEL 5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MetricParams {
    /// Reference acceleration α_ref of N_abs = rms(α_d − ᾱ_d)/α_ref (thesis 6.4), rad/s². Default 100 (E).
    pub alpha_ref: f64,
}

impl Default for MetricParams {
    fn default() -> Self {
        Self { alpha_ref: 100.0 }
    }
}

// ---------------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------------

/// `value` must satisfy `ok`; otherwise an error naming path, value and bound.
fn check(path: &str, value: f64, ok: bool, bound: &str) -> Result<(), ParamError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            path: path.to_string(),
            value,
            bound: bound.to_string(),
        })
    }
}

fn positive(path: &str, v: f64) -> Result<(), ParamError> {
    check(path, v, v > 0.0, "> 0")
}

fn non_negative(path: &str, v: f64) -> Result<(), ParamError> {
    check(path, v, v >= 0.0, ">= 0")
}

impl DrivelineParams {
    /// Rejects physically impossible values, naming the parameter path, its value and the bound.
    pub fn validate(&self) -> Result<(), ParamError> {
        let e = &self.engine;
        positive("engine.inertia", e.inertia)?;
        non_negative("engine.friction_torque", e.friction_torque)?;
        non_negative("engine.oscillating_inertia", e.oscillating_inertia)?;
        let max_points = crate::model::engine::WOT_POINTS;
        if e.wot_speed_rpm.len() != e.wot_torque.len()
            || !(2..=max_points).contains(&e.wot_speed_rpm.len())
        {
            return Err(ParamError::Inconsistent {
                path: "engine.wot_torque".into(),
                reason: format!(
                    "needs as many entries as engine.wot_speed_rpm, between 2 and {max_points}; got {} and {}",
                    e.wot_torque.len(),
                    e.wot_speed_rpm.len()
                ),
            });
        }
        for (k, w) in e.wot_speed_rpm.windows(2).enumerate() {
            check(
                &format!("engine.wot_speed_rpm.{}", k + 1),
                w[1],
                w[1] > w[0],
                &format!("> {} (strictly increasing)", w[0]),
            )?;
        }
        for (k, &t) in e.wot_torque.iter().enumerate() {
            non_negative(&format!("engine.wot_torque.{k}"), t)?;
        }
        for (k, &a) in e.order_amplitude.iter().enumerate() {
            non_negative(&format!("engine.order_amplitude.{k}"), a)?;
        }
        for (k, &p) in e.order_phase_deg.iter().enumerate() {
            check(
                &format!("engine.order_phase_deg.{k}"),
                p,
                p.abs() <= 360.0,
                "within [-360, 360] deg",
            )?;
        }

        let c = &self.converter;
        positive("converter.density", c.density)?;
        positive("converter.r_pump", c.r_pump)?;
        positive("converter.r_turbine", c.r_turbine)?;
        positive("converter.r_stator", c.r_stator)?;
        positive("converter.flow_area", c.flow_area)?;
        positive("converter.path_length", c.path_length)?;
        for (k, &a) in c
            .exit_angle_deg
            .iter()
            .chain(c.inlet_angle_deg.iter())
            .enumerate()
        {
            let path = if k < 3 {
                format!("converter.exit_angle_deg.{k}")
            } else {
                format!("converter.inlet_angle_deg.{}", k - 3)
            };
            check(&path, a, a.abs() < 89.0, "within (-89, 89) deg")?;
        }
        for (k, &s) in c.shock_loss.iter().enumerate() {
            non_negative(&format!("converter.shock_loss.{k}"), s)?;
        }
        non_negative("converter.friction_factor", c.friction_factor)?;
        positive("converter.i_pump", c.i_pump)?;
        positive("converter.i_turbine", c.i_turbine)?;
        positive("converter.i_stator", c.i_stator)?;
        for (k, &s) in c.shape.iter().enumerate() {
            check(&format!("converter.shape.{k}"), s, true, "finite")?;
        }

        let cl = &self.clutch;
        positive("clutch.capacity", cl.capacity)?;
        positive("clutch.dv_rpm", cl.dv_rpm)?;
        positive("clutch.plate_inertia", cl.plate_inertia)?;

        let d = &self.damper;
        positive("damper.k1_nm_per_deg", d.k1_nm_per_deg)?;
        non_negative("damper.k2_nm_per_deg", d.k2_nm_per_deg)?;
        positive("damper.k_stop_nm_per_deg", d.k_stop_nm_per_deg)?;
        check(
            "damper.phi1_deg",
            d.phi1_deg,
            d.phi1_deg > 0.0 && d.phi1_deg < 90.0,
            "within (0, 90) deg",
        )?;
        check(
            "damper.phi2_deg",
            d.phi2_deg,
            d.phi2_deg > 0.0 && d.phi2_deg < 90.0,
            "within (0, 90) deg",
        )?;
        non_negative("damper.c1", d.c1)?;
        non_negative("damper.c2", d.c2)?;
        non_negative("damper.c_stop", d.c_stop)?;
        positive("damper.p95_deg", d.p95_deg)?;

        let t = &self.transmission;
        positive("transmission.input_inertia", t.input_inertia)?;
        if t.stages.is_empty() {
            return Err(ParamError::Inconsistent {
                path: "transmission.stages".into(),
                reason: "needs at least one stage (its output rotor is the differential)".into(),
            });
        }
        for (k, s) in t.stages.iter().enumerate() {
            let p = |f: &str| format!("transmission.stages.{k}.{f}");
            if !s.rigid {
                positive(&p("stiffness"), s.stiffness)?;
            }
            non_negative(&p("damping"), s.damping)?;
            positive(&p("ratio"), s.ratio)?;
            check(
                &p("backlash_deg"),
                s.backlash_deg,
                (0.0..90.0).contains(&s.backlash_deg),
                "within [0, 90) deg",
            )?;
            positive(&p("output_inertia"), s.output_inertia)?;
        }

        let ss = &self.side_shafts;
        positive("side_shafts.stiffness_each", ss.stiffness_each)?;
        non_negative("side_shafts.damping_each", ss.damping_each)?;
        check(
            "side_shafts.backlash_deg",
            ss.backlash_deg,
            (0.0..90.0).contains(&ss.backlash_deg),
            "within [0, 90) deg",
        )?;

        positive("wheels.inertia_each", self.wheels.inertia_each)?;
        positive("wheels.radius", self.wheels.radius)?;

        let v = &self.vehicle;
        positive("vehicle.mass", v.mass)?;
        non_negative("vehicle.drag_coefficient", v.drag_coefficient)?;
        non_negative("vehicle.frontal_area", v.frontal_area)?;
        non_negative("vehicle.air_density", v.air_density)?;
        non_negative("vehicle.rolling_f0", v.rolling_f0)?;
        non_negative("vehicle.rolling_f1", v.rolling_f1)?;
        positive(
            "vehicle.tyre_slip_stiffness_each",
            v.tyre_slip_stiffness_each,
        )?;
        positive("vehicle.gravity", v.gravity)?;

        let ct = &self.controller;
        check(
            "controller.slip_rpm",
            ct.slip_rpm,
            (0.0..=500.0).contains(&ct.slip_rpm),
            "within [0, 500] rpm",
        )?;
        positive("controller.filter_tau", ct.filter_tau)?;
        check(
            "controller.command",
            ct.command,
            (0.0..=1.0).contains(&ct.command),
            "within [0, 1]",
        )?;
        let max_points = crate::model::control::MAX_TABLE_POINTS;
        if ct.table_speed_rpm.len() != ct.table_slip_rpm.len()
            || ct.table_speed_rpm.len() > max_points
        {
            return Err(ParamError::Inconsistent {
                path: "controller.table_slip_rpm".into(),
                reason: format!(
                    "needs as many entries as controller.table_speed_rpm, at most {max_points}; got {} and {}",
                    ct.table_slip_rpm.len(),
                    ct.table_speed_rpm.len()
                ),
            });
        }
        if !ct.table_speed_rpm.is_empty() && ct.law == ControlLaw::Fixed {
            return Err(ParamError::Inconsistent {
                path: "controller.table_slip_rpm".into(),
                reason: "a slip table needs a feedback law (`default` or `thesis`), not `fixed`"
                    .into(),
            });
        }
        for (k, &n) in ct.table_speed_rpm.iter().enumerate() {
            let prev = if k == 0 {
                f64::NEG_INFINITY
            } else {
                ct.table_speed_rpm[k - 1]
            };
            check(
                &format!("controller.table_speed_rpm.{k}"),
                n,
                n > prev && n > 0.0,
                &if k == 0 {
                    "> 0 rpm".to_string()
                } else {
                    format!("> {prev} (strictly increasing)")
                },
            )?;
        }
        let thesis = ct.law == ControlLaw::Thesis;
        for (k, &s) in ct.table_slip_rpm.iter().enumerate() {
            check(
                &format!("controller.table_slip_rpm.{k}"),
                s,
                s <= 500.0 && if thesis { s > 0.0 } else { s >= 0.0 },
                if thesis {
                    "within (0, 500] rpm (the thesis law divides by the setpoint)"
                } else {
                    "within [0, 500] rpm"
                },
            )?;
        }
        let (ff, kp, ki) = ct.resolved_gains();
        non_negative("controller.k_ff", ff)?;
        non_negative("controller.kp", kp)?;
        non_negative("controller.ki", ki)?;

        let g = &self.governor;
        non_negative("governor.kp", g.kp)?;
        non_negative("governor.ki", g.ki)?;
        positive("governor.tau", g.tau)?;

        let o = &self.operating;
        check(
            "operating.speed_rpm",
            o.speed_rpm,
            (300.0..=7000.0).contains(&o.speed_rpm),
            "within [300, 7000] rpm",
        )?;
        non_negative("operating.torque", o.torque)?;
        check(
            "operating.grade_sin",
            o.grade_sin,
            o.grade_sin.abs() < 0.5,
            "|sin χ| < 0.5",
        )?;

        positive("metrics.alpha_ref", self.metrics.alpha_ref)?;
        Ok(())
    }

    /// Full-load torque at mean engine speed `speed_rpm`, N m: linear interpolation, held at the ends.
    pub fn wot_torque_at(&self, speed_rpm: f64) -> f64 {
        interp_held(
            &self.engine.wot_speed_rpm,
            &self.engine.wot_torque,
            speed_rpm,
        )
    }
}

/// Piecewise-linear interpolation on increasing `xs`, held constant outside.
pub fn interp_held<T: crate::real::Real>(xs: &[T], ys: &[T], x: T) -> T {
    let n = xs.len();
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        return ys[n - 1];
    }
    let k = xs.partition_point(|&v| v <= x).clamp(1, n - 1);
    let w = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
    ys[k - 1] + w * (ys[k] - ys[k - 1])
}

// ---------------------------------------------------------------------------------------------
// Dotted paths
// ---------------------------------------------------------------------------------------------

impl DrivelineParams {
    /// Every leaf path of the tree, in declaration order (`engine.inertia`, …, `transmission.stages.0.ratio`).
    pub fn leaf_paths(&self) -> Vec<String> {
        let mut out = Vec::new();
        let v = serde_json::to_value(self).expect("parameters serialise");
        collect_leaves(&v, String::new(), &mut out);
        out
    }

    /// The value at a dotted path, as JSON (numbers, strings, booleans, arrays).
    pub fn get_path(&self, path: &str) -> Result<serde_json::Value, ParamError> {
        let v = serde_json::to_value(self).expect("parameters serialise");
        let mut cur = &v;
        for seg in path.split('.') {
            cur = match cur {
                serde_json::Value::Object(m) => m.get(seg),
                serde_json::Value::Array(a) => seg.parse::<usize>().ok().and_then(|i| a.get(i)),
                _ => None,
            }
            .ok_or_else(|| self.unknown_path(path))?;
        }
        Ok(cur.clone())
    }

    /// Overrides the parameter at `path` with `value` (a grid's `[base]` entry or one axis value).
    ///
    /// The type must match the field's (a number for a number, `"thesis"` for a law, …); an optional
    /// field takes a number. Unknown paths get the nearest valid path as a suggestion.
    pub fn set_path(&mut self, path: &str, value: serde_json::Value) -> Result<(), ParamError> {
        let mut tree = serde_json::to_value(&*self).expect("parameters serialise");
        {
            let mut cur = &mut tree;
            for seg in path.split('.') {
                let next = match cur {
                    serde_json::Value::Object(m) => m.get_mut(seg),
                    serde_json::Value::Array(a) => {
                        seg.parse::<usize>().ok().and_then(move |i| a.get_mut(i))
                    }
                    _ => None,
                };
                match next {
                    Some(n) => cur = n,
                    None => return Err(self.unknown_path(path)),
                }
            }
            let compatible = matches!(
                (&*cur, &value),
                (serde_json::Value::Number(_), serde_json::Value::Number(_))
                    | (serde_json::Value::Null, serde_json::Value::Number(_))
                    | (serde_json::Value::Null, serde_json::Value::Null)
                    | (serde_json::Value::Bool(_), serde_json::Value::Bool(_))
                    | (serde_json::Value::String(_), serde_json::Value::String(_))
                    | (serde_json::Value::Array(_), serde_json::Value::Array(_))
            );
            if !compatible {
                return Err(ParamError::WrongType {
                    path: path.to_string(),
                    expected: json_kind(cur).to_string(),
                    found: json_kind(&value).to_string(),
                });
            }
            *cur = value;
        }
        *self = serde_json::from_value(tree).map_err(|e| ParamError::WrongType {
            path: path.to_string(),
            expected: "a value the field accepts".into(),
            found: e.to_string(),
        })?;
        Ok(())
    }

    fn unknown_path(&self, path: &str) -> ParamError {
        let paths = self.leaf_paths();
        let suggestion = nearest(path, paths.iter().map(String::as_str));
        ParamError::UnknownPath {
            path: path.to_string(),
            suggestion,
        }
    }
}

fn json_kind(v: &serde_json::Value) -> &'static str {
    match v {
        serde_json::Value::Null => "a number (optional field)",
        serde_json::Value::Bool(_) => "a boolean",
        serde_json::Value::Number(_) => "a number",
        serde_json::Value::String(_) => "a string",
        serde_json::Value::Array(_) => "an array",
        serde_json::Value::Object(_) => "a table",
    }
}

fn collect_leaves(v: &serde_json::Value, prefix: String, out: &mut Vec<String>) {
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        serde_json::Value::Object(m) => {
            for (k, child) in m {
                collect_leaves(child, join(k), out);
            }
        }
        serde_json::Value::Array(a) if a.iter().any(|x| x.is_object()) => {
            for (i, child) in a.iter().enumerate() {
                collect_leaves(child, join(&i.to_string()), out);
            }
        }
        serde_json::Value::Array(a) => {
            out.push(prefix.clone());
            for i in 0..a.len() {
                out.push(join(&i.to_string()));
            }
        }
        _ => out.push(prefix),
    }
}

/// The candidate with the smallest edit distance to `word`, if it is close enough to be a likely typo.
pub fn nearest<'a>(word: &str, candidates: impl Iterator<Item = &'a str>) -> Option<String> {
    let mut best: Option<(usize, &str)> = None;
    for c in candidates {
        let d = levenshtein(word, c);
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.filter(|&(d, c)| d <= (c.len().max(word.len()) / 3).max(2))
        .map(|(_, c)| c.to_string())
}

fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn defaults_validate() {
        DrivelineParams::default().validate().unwrap();
    }

    #[test]
    fn set_path_overrides_and_checks_types() {
        let mut p = DrivelineParams::default();
        p.set_path("damper.phi1_deg", json!(20.0)).unwrap();
        assert_eq!(p.damper.phi1_deg, 20.0);
        p.set_path("transmission.stages.1.ratio", json!(3.0))
            .unwrap();
        assert_eq!(p.transmission.stages[1].ratio, 3.0);
        p.set_path("controller.ki", json!(0.02)).unwrap();
        assert_eq!(p.controller.ki, Some(0.02));
        p.set_path("controller.law", json!("thesis")).unwrap();
        assert_eq!(p.controller.law, ControlLaw::Thesis);
        let err = p.set_path("controller.law", json!("pid")).unwrap_err();
        assert!(err.to_string().contains("controller.law"), "{err}");
        let err = p.set_path("damper.phi1_deg", json!("wide")).unwrap_err();
        assert!(matches!(err, ParamError::WrongType { .. }), "{err}");
    }

    #[test]
    fn unknown_path_suggests_nearest() {
        let mut p = DrivelineParams::default();
        match p.set_path("damper.ph1_deg", json!(1.0)).unwrap_err() {
            ParamError::UnknownPath { suggestion, .. } => {
                assert_eq!(suggestion.as_deref(), Some("damper.phi1_deg"))
            }
            e => panic!("unexpected {e}"),
        }
    }

    #[test]
    fn out_of_range_names_path_value_and_bound() {
        let mut p = DrivelineParams::default();
        p.engine.inertia = -0.1;
        let msg = p.validate().unwrap_err().to_string();
        assert!(
            msg.contains("engine.inertia") && msg.contains("-0.1") && msg.contains("> 0"),
            "{msg}"
        );

        let mut p = DrivelineParams::default();
        p.damper.phi2_deg = 95.0;
        let msg = p.validate().unwrap_err().to_string();
        assert!(
            msg.contains("damper.phi2_deg") && msg.contains("95") && msg.contains("(0, 90)"),
            "{msg}"
        );

        let mut p = DrivelineParams::default();
        p.clutch.capacity = 0.0;
        let msg = p.validate().unwrap_err().to_string();
        assert!(
            msg.contains("clutch.capacity") && msg.contains("> 0"),
            "{msg}"
        );
    }

    #[test]
    fn slip_table_is_validated_by_entry() {
        let with = |speeds: Vec<f64>, slips: Vec<f64>| {
            let mut p = DrivelineParams::default();
            p.set_path("controller.table_speed_rpm", json!(speeds))
                .unwrap();
            p.set_path("controller.table_slip_rpm", json!(slips))
                .unwrap();
            p.validate()
        };
        with(vec![1000.0, 1500.0], vec![30.0, 20.0]).unwrap();
        let e = with(vec![1000.0, 1500.0], vec![30.0])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("controller.table_slip_rpm") && e.contains("as many entries"),
            "{e}"
        );
        let e = with(vec![1000.0, 900.0], vec![30.0, 20.0])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("controller.table_speed_rpm.1") && e.contains("strictly increasing"),
            "{e}"
        );
        let e = with(vec![1000.0, 1500.0], vec![30.0, -1.0])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("controller.table_slip_rpm.1") && e.contains("[0, 500]"),
            "{e}"
        );
        let mut p = DrivelineParams::default();
        p.controller.table_speed_rpm = vec![1000.0];
        p.controller.table_slip_rpm = vec![30.0];
        p.controller.law = ControlLaw::Fixed;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("feedback law"), "{e}");
    }

    #[test]
    fn interpolation_is_held_at_the_ends() {
        let p = DrivelineParams::default();
        assert_eq!(p.wot_torque_at(500.0), 140.0);
        assert_eq!(p.wot_torque_at(9000.0), 235.0);
        assert!((p.wot_torque_at(1125.0) - 172.5).abs() < 1e-12);
    }
}

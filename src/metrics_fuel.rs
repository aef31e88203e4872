//! Fuel from the engine's fuel map, per window (docs/model.md §5.1), on the host after the run: the
//! fuel rate, the fuel per distance and the extra fuel against a locked clutch at the same vehicle
//! operating point. Without a map (`engine.fuel_map_*` empty) there are no fuel metrics and their
//! columns are empty.
//!
//! * **Fuel rate.** A BSFC map is quasi-static (cycle-averaged on a dynamometer), so it is read at
//!   the window's mean speed n̄ (`mean_speed_rpm`) and mean brake torque T̄ (`engine_torque_mean`,
//!   the governor's T_m): `ṁ = BSFC(n̄, T̄)·P̄` with `P̄ = ω̄·T̄`. The mean power is ω̄·T̄, not the mean
//!   of ω·T_e: that product is not a metric, and the mean of ω·T_e also holds the power the
//!   pulsation exchanges with the speed ripple, which a dynamometer map does not see.
//! * **Vehicle speed.** Not integrated; derived from the mean speeds. Assumption: a periodic
//!   steady state over the window, so that every compliant connection's twist returns and the mean
//!   speeds follow the ratios: ω̄_t = n̄ − s̄ (`slip_mean_rpm`), ω̄_rim = ω̄_t / i_total, and the
//!   vehicle speed v̄ is constant over the window, where the tyre law balances the road load
//!   (`Vehicle::steady_speed`, on the instance's road grade). In a ramp window the vehicle
//!   accelerates a little within the window; v̄ is then the quasi-steady speed.
//! * **Fuel per distance.** `L/100 km = ṁ / (ρ_f v̄) · 10⁸` (ṁ in kg/s, ρ_f = `engine.fuel_density_kg_per_m3`).
//! * **Extra fuel against locked.** The same vehicle operating point — the same vehicle speed v̄ on
//!   the same road — with the clutch locked: the engine then turns at the turbine's mean speed
//!   ω̄_t, and its torque is that of the model's own equilibrium (docs/model.md §4) of the locked
//!   driveline at ω̄_t on the instance's grade. The reference is quasi-static (no second
//!   simulation): `Δṁ = ṁ − BSFC(ω̄_t, T_lock)·ω̄_t T_lock`, and `ΔL/100 km` of it at v̄. Only for
//!   `steady` windows: in a ramp the engine's torque also accelerates the car and its own rotor,
//!   which the equilibrium does not hold, so the columns are empty there.

use crate::metrics::WindowMetrics;
use crate::model::equilibrium::{equilibrium, Load};
use crate::model::fuel_map::FuelMap;
use crate::model::params::{ControlLaw, DrivelineParams};
use crate::model::plant::{Plant, SpeedReference};
use crate::scenario::{Instance, Scenario};
use crate::units::{RAD_S_TO_RPM, RPM_TO_RAD_S};

/// The fuel columns of metrics.csv, in the order of [`FuelMetrics::values`].
pub const FUEL_COLUMNS: [&str; 6] = [
    "bsfc_g_per_kwh",
    "fuel_rate_g_per_h",
    "vehicle_speed_kmh",
    "fuel_l_per_100km",
    "fuel_extra_g_per_h",
    "fuel_extra_l_per_100km",
];

/// Whether `plan`'s instances have a fuel map, so that metrics.csv has the fuel columns: the base
/// parameters have one, or an axis sets one of its arrays. (A map file cannot be an axis value.)
pub fn plan_has_fuel(plan: &crate::grid::SweepPlan) -> bool {
    has_fuel(&plan.base, &plan.axes())
}

/// Whether instances of the base parameters `base` with the swept paths `axes` have a fuel map.
pub fn has_fuel<S: AsRef<str>>(base: &DrivelineParams, axes: &[S]) -> bool {
    !base.engine.fuel_map_bsfc_g_per_kwh.is_empty()
        || axes
            .iter()
            .any(|a| a.as_ref().starts_with("engine.fuel_map"))
}

/// The fuel metrics of one window. `None`: not defined there (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct FuelMetrics {
    /// BSFC(n̄, T̄), g/kWh.
    pub bsfc_g_per_kwh: f64,
    /// ṁ = BSFC·ω̄ T̄, g/h.
    pub fuel_rate_g_per_h: f64,
    /// v̄, km/h.
    pub vehicle_speed_kmh: f64,
    /// ṁ/(ρ_f v̄), L/100 km; `None` at v̄ = 0.
    pub fuel_l_per_100km: Option<f64>,
    /// ṁ − ṁ_locked, g/h; `None` outside `steady` or without a locked equilibrium.
    pub fuel_extra_g_per_h: Option<f64>,
    /// The same per distance, L/100 km.
    pub fuel_extra_l_per_100km: Option<f64>,
}

impl FuelMetrics {
    /// The values in the order of [`FUEL_COLUMNS`], `None` where not defined.
    pub fn values(&self) -> [Option<f64>; 6] {
        [
            Some(self.bsfc_g_per_kwh),
            Some(self.fuel_rate_g_per_h),
            Some(self.vehicle_speed_kmh),
            self.fuel_l_per_100km,
            self.fuel_extra_g_per_h,
            self.fuel_extra_l_per_100km,
        ]
    }
}

/// The fuel rate `BSFC(n, T)·ω T`, g/h, at mean speed `speed_rpm` and mean brake torque `torque_nm`
/// (BSFC in g/kWh times power in kW).
pub fn fuel_rate_g_per_h(map: &FuelMap, speed_rpm: f64, torque_nm: f64) -> f64 {
    map.bsfc(speed_rpm, torque_nm) * mean_power_w(speed_rpm, torque_nm) / 1000.0
}

/// Mean engine power `P̄ = ω̄·T̄`, W.
pub fn mean_power_w(speed_rpm: f64, torque_nm: f64) -> f64 {
    speed_rpm * RPM_TO_RAD_S * torque_nm
}

/// Fuel per distance, L/100 km, of fuel rate `g_per_h` at `speed_m_s` with fuel density
/// `density`, kg/m³: `ṁ/(ρ v)` m³/m, times 10³ L/m³ and 10⁵ m per 100 km.
pub fn litres_per_100km(g_per_h: f64, speed_m_s: f64, density: f64) -> Option<f64> {
    (speed_m_s > 0.0).then(|| g_per_h / 3.6e6 / (density * speed_m_s) * 1.0e8)
}

/// The parameters of the locked reference: the same driveline with the controller holding zero
/// slip (the clutch fully applied, `Law::Locked`).
pub fn locked(p: &DrivelineParams) -> DrivelineParams {
    let mut q = p.clone();
    q.controller.law = ControlLaw::Default;
    q.controller.slip_rpm = 0.0;
    q.controller.table_speed_rpm.clear();
    q.controller.table_slip_rpm.clear();
    q.controller.table_torque_nm.clear();
    q
}

/// What the fuel metrics of an instance's windows need besides the windows.
struct Context {
    map: FuelMap,
    density: f64,
    plant: Plant<f64>,
    grade_sin: f64,
    steady: bool,
    locked: DrivelineParams,
}

/// The fuel metrics of each of an instance's windows (`None` for a window without metrics), or
/// no entries at all when the parameters have no fuel map or the instance cannot be prepared
/// (its status already says why).
pub fn instance_fuel(
    p: &DrivelineParams,
    scenario: &Scenario,
    windows: &[Option<WindowMetrics>],
) -> Vec<Option<FuelMetrics>> {
    let Ok(Some(map)) = FuelMap::of(&p.engine) else {
        return Vec::new();
    };
    let Ok(inst) = Instance::prepare(p, scenario) else {
        return Vec::new();
    };
    let cx = Context {
        map,
        density: p.engine.fuel_density_kg_per_m3,
        grade_sin: inst.equilibrium.grade_sin,
        plant: inst.plant,
        steady: matches!(scenario, Scenario::Steady(_)),
        locked: locked(p),
    };
    windows
        .iter()
        .map(|w| w.as_ref().map(|m| cx.window(m)))
        .collect()
}

impl Context {
    fn window(&self, m: &WindowMetrics) -> FuelMetrics {
        let (n, t) = (m.mean_speed_rpm, m.engine_torque_mean);
        let rate = fuel_rate_g_per_h(&self.map, n, t);
        let w_t = (n - m.slip_mean_rpm) * RPM_TO_RAD_S;
        let v = self
            .plant
            .vehicle
            .steady_speed(w_t / self.plant.chain.total_ratio());
        let per_100km = litres_per_100km(rate, v, self.density);
        let locked_rate = self.steady.then(|| self.locked_rate(w_t)).flatten();
        let extra = locked_rate.map(|r| rate - r);
        FuelMetrics {
            bsfc_g_per_kwh: self.map.bsfc(n, t),
            fuel_rate_g_per_h: rate,
            vehicle_speed_kmh: v * 3.6,
            fuel_l_per_100km: per_100km,
            fuel_extra_g_per_h: extra,
            fuel_extra_l_per_100km: extra.and_then(|x| litres_per_100km(x, v, self.density)),
        }
    }

    /// The locked driveline's fuel rate at engine speed `w` (rad/s) on this instance's road:
    /// its equilibrium torque, then the map. `None` when it has no equilibrium there (e.g. the
    /// load exceeds full load).
    fn locked_rate(&self, w: f64) -> Option<f64> {
        let speed = w * RAD_S_TO_RPM;
        let plant = Plant::compile(
            &self.locked,
            SpeedReference {
                w0: w,
                rate: 0.0,
                t_ramp: 0.0,
            },
        )
        .ok()?;
        let eq = equilibrium(&plant, &self.locked, speed, Load::Grade(self.grade_sin)).ok()?;
        Some(fuel_rate_g_per_h(&self.map, speed, eq.engine_torque))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_of_the_fuel_per_distance() {
        // 5 kg/h at 100 km/h is 5 kg per 100 km, 5/0.745 = 6.711 L at 745 kg/m³.
        let l = litres_per_100km(5000.0, 100.0 / 3.6, 745.0).unwrap();
        assert!((l - 5.0 / 0.745).abs() < 1e-12, "{l}");
        assert_eq!(litres_per_100km(5000.0, 0.0, 745.0), None);
    }
}

"""What every section and key of a run configuration means, with units and allowed ranges.

These strings are the comments of ``mjleg config init`` and the reference of ``docs/configuration.md``;
``tests/test_config.py`` checks that every key of every section has one.
"""

from __future__ import annotations

__all__ = ["SECTION_DOCS", "KEY_DOCS"]

#: One line per section (the template's section comment).
SECTION_DOCS: dict[str, str] = {
    "gait": "the reference stride and its processing (mjleg replay --help lists the accepted CSV columns)",
    "knee": "the knee's actuation unit (replay, check-lock; optimize and study use it for the joint not "
    "optimised); SI units, angles in rad",
    "ankle": "the ankle's actuation unit (as [knee])",
    "drivetrain": "transmission loss model (eqs. 9-11)",
    "motor_model": "DC motor electrical model (eqs. 12-17)",
    "thermal": "winding temperature model",
    "supply": "battery, ultracapacitor and boost converter (energy transfer between the joints)",
    "limits": "feasibility limits of optimize and study",
    "rollout": "MuJoCo stride rollout",
    "optimise": "what mjleg optimize optimises, and the swarm of optimize and study",
    "motors": "the paper's motors' figures (Table I or the datasheets) and a user motor file extending the "
              "built-in catalogue (format: docs/configuration.md)",
}

_UNIT = {
    "config": "sea | fss (ankle only) | lps",
    "motor": "motor key (EC30_4p, EC22_4p, FH3274_BP4, or a key of the [motors] file) or the paper's "
             "name (EC30-4p, EC22-4p, BP3274-4p), written as the key",
    "series_stiffness": "K_s, series spring [N·m/rad], [1, 1e6]",
    "reduction": "N_red, total reduction motor -> joint (ball screw 150 x gearhead) [-], (1, 1e5]",
    "parallel_stiffness": "K_p, parallel spring [N·m/rad], [0, 1e6]; > 0 for fss and lps",
    "engagement_angle": "theta_r [rad], [-pi/2, pi/2]",
    "limit_stiffness": "K_p2, knee hyperextension stop [N·m/rad], [0, 1e6]; 0 at the ankle",
    "limit_angle": "angle below which the knee stop acts [rad], [-pi/4, pi/4]",
}

#: ``{section: {key: comment}}``; the comment gives the unit and the allowed range or choices.
KEY_DOCS: dict[str, dict[str, str]] = {
    "gait": {
        "file": "stride CSV (relative to this file); leave out for the embedded Winter (2009) stride",
        "subject_mass_kg": "mass the moments are scaled to [kg], [20, 250]",
        "period_s": "stride period [s], [0.4, 3]; leave out for the file's '# period_s' line, else its "
        "time_s "
        "span (the embedded stride: 1.06 s, the paper's)",
        "data_mass_kg": "the file's subject mass [kg], [20, 250], when its moments are in N·m and it has no "
        "'# subject_mass_kg =' line; leave out otherwise",
        "cutoff_hz": "zero-phase low-pass cut-off [Hz], [0.5, 100]; 0 = no filter",
        "closure_fraction": "fraction of the stride blended at each end to close the loop [-], (0, 0.25]",
        "derivative": "central (2nd-order centred difference, the paper's) | spline (analytic spline "
        "derivatives)",
        "kinematics": "tabulated (the data's joint angles) | segments (from the segment angles, foot "
        "grounded); leave out for the command's default (check-lock segments, else tabulated)",
        "torques": "gait (the data's moments) | dynamics (inverse dynamics of the leg model itself)",
    },
    "knee": dict(_UNIT),
    "ankle": {
        **_UNIT,
        "limit_stiffness": "must be 0 (the hyperextension stop is a knee feature)",
        "limit_angle": "unused at the ankle [rad], [-pi/4, pi/4]",
    },
    "drivetrain": {
        "gearhead_ratio_basis": "ratio eta_g is looked up at: gearhead (N_red / screw_reduction) | total "
        "(N_red, the paper's wording)",
        "gearhead_model": "stage (maxon stage-loss fit) | table (catalogue points) | constant "
        "(gearhead_efficiency); every model: lookup ratio <= 1 = no gearhead, eta_g = 1",
        "gearhead_efficiency": "eta_g of the constant model [-], (0, 1]",
        "screw_efficiency": "eta_s of the ball screw [-], (0, 1]",
        "screw_reduction": "ball-screw/lever reduction [-], > 0",
        "efficiency_mode": "direction (eq. 11: divide when driving, multiply when back-driven) | divisor "
        "(always divide)",
        "viscous_friction": "add the motor's viscous friction b·omega (if the motor data give b > 0)",
        "gearhead_inertia": "add the reference gearhead's input inertia",
    },
    "motor_model": {
        "efficiency_factor": "apply the eta_me factor of eqs. 16-17 (false: eta_me-free)",
        "inductance": "add L·di/dt to the voltage (when the motor data give L > 0)",
        "winding_temperature_C": "take R at this winding temperature [°C], [-50, 300]; leave out for the "
        "datasheet reference temperature",
    },
    "thermal": {
        "model": "two_node (winding + housing) | one_node",
        "ambient_C": "ambient temperature [°C], [-50, 100]",
        "alpha_per_K": "temperature coefficient of the winding resistance [1/K], [0, 0.01]",
        "temperature_dependent_resistance": "scale R with the winding temperature",
        "settle_tolerance_K": "tolerance of the cold-start settling count [K], > 0",
    },
    "supply": {
        "battery_voltage_V": "u_batt [V], (0, 1000]; also the optimiser's voltage limit",
        "diode_threshold_V": "u_ft, diode forward threshold [V], [0, 5], below battery_voltage_V",
        "supply_resistance_ohm": "R_s, battery + wiring + diode slope resistance [ohm], (0, 100]",
        "capacitance_F": "C, ultracapacitor [F], (0, 1e5]",
        "capacitor_initial_V": "u_cap at the first stride [V], (0, 1000]",
        "capacitor_rated_V": "rated cell voltage [V], (0, 1000]; exceeding it warns",
        "boost_gain": "G_cap [-], (0, 1000]; leave out for (u_batt - u_ft) / u_cap0",
        "boost_efficiency": "eta_b [-], (0, 1]; 1 = ideal regeneration through the converter",
        "max_strides": "most strides integrated to the periodic steady state, [1, 100000]",
        "drift_tolerance_V": "steady state when u_cap moves less than this per stride [V], > 0",
        "rtol": "relative tolerance of the capacitor ODE (a stride's u_cap and energies), [1e-13, 1e-3]",
    },
    "limits": {
        "set": "named limit set: paper | strict (paper + gearhead input speed and output torque)",
        "voltage": "relaxation factor on the peak-voltage limit [-], [1, 100]",
        "rms_torque": "relaxation factor on the RMS-torque limit (the motor's nominal torque) [-], [1, 100]",
        "motor_speed": "relaxation factor on the motor's maximum speed [-], [1, 100]",
        "gearhead_speed": "relaxation factor on the gearhead's maximum input speed [-], [1, 100]",
        "winding_temperature": "relaxation factor on the maximum winding temperature [-], [1, 100]",
        "gearhead_torque_rms": "relaxation factor on the gearhead's continuous output torque [-], [1, 100] "
        "(strict set only)",
        "gearhead_torque_peak": "relaxation factor on the gearhead's intermittent output torque [-], "
        "[1, 100] (strict set only)",
    },
    "rollout": {
        "timestep": "MuJoCo timestep [s], [1e-4, 5e-3]; leave out for the command's default (1 ms; quick "
        "study 2 ms)",
        "smoothing_window": "running mean on the measured parallel/limit torques [s], [0, 0.2]",
        "periodic_tolerance": "strides agreeing to this are periodic [N·m], (0, 1]",
        "max_strides": "most measured strides of a replay/check-lock, [1, 50] (the optimiser measures 1)",
        "settle_time": "controller settling before the measured strides [s], (0, 0.5]",
    },
    "optimise": {
        "joint": "optimize: knee | ankle",
        "actuator": "optimize: sea | fss (ankle) | lps",
        "motor": "optimize: motor key or paper name",
        "study_motors": "study: the motors to run",
        "swarm_size": "particles, >= 2; leave out for the command's default (40; quick study 6)",
        "iterations": "iterations, >= 1; leave out for the command's default (optimize 100, study 50, "
        "quick 4)",
        "seed": "swarm seed, >= 0 (same seed, same result)",
        "energy_weight": "weight of the energy per stride [1/J], [0, 1e6]",
        "power_weight": "weight of the peak electrical power [1/W], [0, 1e6]; not both weights 0",
        "bounds": 'bound overrides, e.g. { "ankle.series_stiffness" = [200.0, 2000.0] } (SI units, rad)',
        "relax_if_infeasible": "relaxation steps tried while no design is feasible, e.g. "
        "[{ rms_torque = 1.2 }, { rms_torque = 1.4 }]; leave out for the command's "
        "default (optimize none, study x1.2 then x1.4)",
    },
    "motors": {
        "data": "figures of the paper's three motors: table1 (the paper's Table I, as the study uses them, "
                "so every command gives one number for one design) | datasheet (the manufacturers' "
                "datasheets)",
        "file": "TOML file with [motors.<key>] tables (relative to this file); leave out for none",
        "override": "let a user motor replace a built-in motor of the same key",
    },
}

"""Every key of a ``mjleg replay --json`` result file: its type, unit and meaning.

The source of ``docs/reference/replay.schema.json`` and ``docs/reference/replay-json.md`` (written by
``docs/make_reference.py``). Paths are dotted; ``<joint>`` is ``knee`` or ``ankle`` (only the joints the gait
holds), ``<mode>`` the supply mode ``with_transfer`` or ``without_transfer``, ``<winding>`` the passive
fallback's ``open`` or ``shorted`` winding, ``[]`` an element of a list. One line per key,
``path ; type ; unit ; meaning`` (indented lines continue it). Types: ``number``, ``integer``, ``string``,
``boolean``, ``array``, ``object``, ``number|string`` (a number or "inf"); a trailing ``?`` means the value
may be ``null`` (not applicable, or not computed). Keys in :data:`OPTIONAL` may be absent. The
``configuration`` block is described by the run configuration's own key documentation
(``mjleg.config.docs``).
"""

from __future__ import annotations

TABLE = """\
period_s ; number ; s ; stride period simulated
strides_run ; integer ; - ; strides the rollout ran to reach the periodic state
periodicity_residual_Nm ; number ; N·m ; largest motor-torque change between the last two strides
joints_simulated ; array ;  ; the joints simulated (a one-joint gait simulates one)
design_from_builtin ; array ;  ; optional: joints or joint.field names the design file did not give, taken
    from the built-in design
input_sha256 ; object ;  ; optional: SHA-256 of each input file (gait, motors), by role
joints ; object ;  ; mechanics of each simulated joint (MuJoCo rollout)
joints.<joint>.config ; string ;  ; actuation configuration: sea, fss, lps
joints.<joint>.peak_actuator_torque_lossless_Nm ; number ; N·m ; peak motor-shaft torque, lossless (MuJoCo
    actuator force)
joints.<joint>.rms_actuator_torque_lossless_Nm ; number ; N·m ; RMS of the same (the RMS-torque limit bounds
    the lossy torque, electrical.energy)
joints.<joint>.peak_motor_speed_rad_s ; number ; rad/s ; peak motor speed
joints.<joint>.peak_gait_torque_Nm ; number ; N·m ; peak joint torque the gait demands
joints.<joint>.torque_error_rms_Nm ; number ; N·m ; RMS of delivered minus gait torque
joints.<joint>.torque_error_rms_percent_of_peak ; number? ; % ; the same, % of the peak gait torque (null
    for a passive joint)
joints.<joint>.tracking_error_rms_deg ; number ; ° ; RMS joint-angle tracking error
joints.<joint>.peak_parallel_torque_Nm ; number ; N·m ; peak parallel-spring torque
joints.<joint>.peak_limit_torque_Nm ; number ; N·m ; peak knee-stop torque (0 at the ankle)
joints.<joint>.lock_events ; array ;  ; the overcenter lock's transitions in the stride
joints.<joint>.lock_events.[].time_s ; number ; s ; time from the data's heel contact
joints.<joint>.lock_events.[].percent_stride ; number ; % ; the same in % of the stride
joints.<joint>.lock_events.[].from ; string ;  ; state before: free, armed, locked, fixed
joints.<joint>.lock_events.[].to ; string ;  ; state after
joints.<joint>.lock_events.[].cause ; string ;  ; what triggered it
joints.<joint>.lock_events.[].load_Nm ; number ; N·m ; lock constraint load at the transition
joints.<joint>.lock_events.[].angle_deg ; number ; ° ; joint angle at the transition
gait ; object ;  ; what the gait file was understood to hold
gait.source ; string ;  ; file name, or the embedded Winter (2009) stride
gait.period_s ; number ; s ; stride period
gait.period_source ; string ;  ; where the period came from
gait.file_time_span_s ; number? ; s ; the file's own time span (null for a percent_stride file)
gait.joints ; array ;  ; joints the file holds
gait.force_plate ; boolean ;  ; whether the file has a ground-reaction column
gait.subject_mass_kg ; number ; kg ; mass the moments are scaled to
gait.cutoff_hz ; number? ; Hz ; low-pass cut-off (null: unfiltered)
gait.kinematics ; string ;  ; tabulated or segments
gait.torques ; string ;  ; gait or dynamics
gait.hip_correction_max_mm ; number? ; mm ; largest hip-path correction of the segment kinematics
gait.dataset ; object ;  ; optional: the published dataset a FILE#selector gait was read from
    (docs/howto/activities.md)
gait.dataset.layout ; string ;  ; locohub or camargo
gait.dataset.file ; string ;  ; the data file (LocoHub) or subject folder (Camargo) read
gait.dataset.selection ; string ;  ; the selector, key=value pairs joined by &
gait.dataset.subjects ; array ;  ; the subjects whose cycles were averaged
gait.dataset.subject_masses_kg ; array ; kg ; their body masses (null where the data do not say)
gait.dataset.cycles ; integer ; - ; gait cycles averaged into the stride
gait.dataset.period_spread_s ; number? ; s ; standard deviation of the cycle durations (null: no durations)
gait.dataset.toe_off_source ; string ;  ; where the stance phase came from
gait.dataset.notes ; array ;  ; conversions and assumptions of the reader
contact ; object? ;  ; MuJoCo foot contact against the data's stance (null without a force plate)
contact.heel_strike_error_ms ; number? ; ms ; MuJoCo heel contact − the data's
contact.toe_off_error_ms ; number? ; ms ; MuJoCo toe-off − the data's
contact.stance_max_foot_height_mm ; number ; mm ; highest lowest-point of the foot during stance
contact.stance_contact_fraction ; number ; - ; share of stance in MuJoCo contact
contact_note ; string? ;  ; why contact is null, and what to add
electrical ; object ;  ; every electrical stage's summary
electrical.stages ; array ;  ; the stages run, in order
electrical.gearhead_ratio_basis ; string ;  ; gearhead or total: the ratio η_g is looked up at
electrical.drivetrain ; object ;  ; transmission losses (eqs. 9–11)
electrical.drivetrain.<joint>.chain_efficiency ; number ; - ; gearhead × screw efficiency
electrical.drivetrain.<joint>.gearhead_efficiency ; number ; - ; gearhead efficiency η_g
electrical.drivetrain.<joint>.gearhead_ratio ; number ; - ; gearhead ratio N_red / screw reduction
electrical.drivetrain.<joint>.lookup_ratio ; number ; - ; ratio η_g was looked up at
electrical.drivetrain.<joint>.gearhead_loss_applied ; boolean ;  ; false without a gearhead stage
electrical.drivetrain.<joint>.gearhead_inertia_applied ; boolean ;  ; gearhead inertia added
electrical.drivetrain.<joint>.viscous_friction_applied ; boolean ;  ; viscous friction added
electrical.drivetrain.<joint>.peak_input_speed ; number ; rad/s ; peak gearhead input speed
electrical.drivetrain.<joint>.input_speed_limit ; number? ; rad/s ; gearhead input-speed limit
electrical.drivetrain.options ; object ;  ; the drivetrain options used ([drivetrain] keys)
electrical.drivetrain.options.gearhead_ratio_basis ; string ;  ; [drivetrain] gearhead_ratio_basis
electrical.drivetrain.options.gearhead_model ; string ;  ; [drivetrain] gearhead_model
electrical.drivetrain.options.gearhead_efficiency ; number ; - ; [drivetrain] gearhead_efficiency
electrical.drivetrain.options.screw_efficiency ; number ; - ; [drivetrain] screw_efficiency
electrical.drivetrain.options.screw_reduction ; number ; - ; [drivetrain] screw_reduction
electrical.drivetrain.options.efficiency_mode ; string ;  ; [drivetrain] efficiency_mode
electrical.drivetrain.options.viscous_friction ; boolean ;  ; [drivetrain] viscous_friction
electrical.drivetrain.options.gearhead_inertia ; boolean ;  ; [drivetrain] gearhead_inertia
electrical.motor ; object ;  ; DC motor electrics (eqs. 12–17)
electrical.motor.<joint>.eta_me ; number ; - ; the motor's maximum efficiency η_me applied
electrical.motor.<joint>.resistance ; number ; Ω ; winding resistance used
electrical.motor.<joint>.inductance ; number ; H ; inductance used (0: neglected)
electrical.motor.<joint>.peak_current ; number ; A ; peak motor current
electrical.motor.<joint>.rms_current ; number ; A ; RMS motor current
electrical.motor.<joint>.peak_voltage ; number ; V ; peak motor terminal voltage
electrical.motor.options ; object ;  ; the motor-model options used ([motor_model] keys)
electrical.motor.options.efficiency_factor ; boolean ;  ; [motor_model] efficiency_factor
electrical.motor.options.inductance ; boolean ;  ; [motor_model] inductance
electrical.motor.options.winding_temperature_C ; number? ; °C ; [motor_model] winding_temperature_C
electrical.thermal ; object ;  ; winding temperature (periodic steady state)
electrical.thermal.<joint>.peak_winding_temperature ; number? ; °C ; peak winding temperature
electrical.thermal.<joint>.max_winding_temperature ; number ; °C ; the motor's maximum
electrical.thermal.<joint>.within_limit ; boolean ;  ; peak ≤ maximum
electrical.thermal.<joint>.runaway ; boolean ;  ; thermal runaway (no periodic temperature)
electrical.thermal.<joint>.spectral_radius ; number ; - ; of the stride map (≥ 1: runaway)
electrical.thermal.<joint>.strides_to_settle ; integer? ; - ; strides from cold to settled
electrical.thermal.<joint>.periodicity_residual ; number? ; K ; temperature change over the stride
electrical.thermal.options ; object ;  ; the thermal options used ([thermal] keys)
electrical.thermal.options.model ; string ;  ; [thermal] model
electrical.thermal.options.ambient_C ; number ; °C ; [thermal] ambient_C
electrical.thermal.options.alpha_per_K ; number ; 1/K ; [thermal] alpha_per_K
electrical.thermal.options.temperature_dependent_resistance ; boolean ;  ; [thermal]
    temperature_dependent_resistance
electrical.thermal.options.settle_tolerance_K ; number ; K ; [thermal] settle_tolerance_K
electrical.supply ; object ;  ; battery, ultracapacitor and boost converter (eqs. 20–28)
electrical.supply.<mode>.transfer ; boolean ;  ; whether this mode transfers energy
electrical.supply.<mode>.battery_energy ; number? ; J ; battery energy per stride
electrical.supply.<mode>.battery_rms_current ; number? ; A ; battery RMS current
electrical.supply.<mode>.battery_peak_current ; number? ; A ; battery peak current
electrical.supply.<mode>.bus_energy ; number? ; J ; bus energy per stride
electrical.supply.<mode>.dumped_energy ; number? ; J ; regenerated energy burnt in brake resistors
electrical.supply.<mode>.diode_loss ; number? ; J ; diode loss per stride
electrical.supply.<mode>.wiring_loss ; number? ; J ; wiring (R_s) loss per stride
electrical.supply.<mode>.converter_loss ; number? ; J ; boost-converter loss per stride
electrical.supply.<mode>.capacitor_energy_change ; number? ; J ; Δ(½C·u²) over the stride
electrical.supply.<mode>.bookkeeping_error ; number? ; J ; energy balance residual
electrical.supply.<mode>.capacitor_min_voltage ; number? ; V ; lowest u_cap on the steady stride
electrical.supply.<mode>.capacitor_max_voltage ; number? ; V ; highest u_cap on the steady stride
electrical.supply.<mode>.capacitor_peak_voltage_seen ; number? ; V ; highest u_cap seen
electrical.supply.<mode>.peak_driver_gain_knee ; number? ; - ; peak |u_mot|/u_bus, knee (> 1: saturates)
electrical.supply.<mode>.peak_driver_gain_ankle ; number? ; - ; the same, ankle
electrical.supply.<mode>.strides ; integer ; - ; strides integrated to the periodic state
electrical.supply.<mode>.drift ; number? ; V ; u_cap change over the last stride
electrical.supply.<mode>.converged ; boolean ;  ; periodic state reached
electrical.supply.<mode>.depleted ; boolean ;  ; the capacitor ran empty (figures then null)
electrical.supply.<mode>.depleted_stride ; integer? ; - ; stride it ran empty in
electrical.supply.<mode>.depleted_time ; number? ; s ; time in that stride
electrical.supply.<mode>.depleted_fraction ; number? ; - ; the same as a fraction of the stride
electrical.supply.<mode>.depleted_bus_power ; number? ; W ; bus power at that instant
electrical.supply.boost_gain ; number ; - ; boost-converter gain G_cap used
electrical.supply.joints ; array ;  ; joints the supply model covers
electrical.supply.transfer_note ; string ;  ; note on energy transfer (one-joint gaits)
electrical.supply.options ; object ;  ; the supply options used ([supply] keys)
electrical.supply.options.battery_voltage_V ; number ; V ; [supply] battery_voltage_V
electrical.supply.options.diode_threshold_V ; number ; V ; [supply] diode_threshold_V
electrical.supply.options.supply_resistance_ohm ; number ; Ω ; [supply] supply_resistance_ohm
electrical.supply.options.capacitance_F ; number ; F ; [supply] capacitance_F
electrical.supply.options.capacitor_initial_V ; number ; V ; [supply] capacitor_initial_V
electrical.supply.options.capacitor_rated_V ; number ; V ; [supply] capacitor_rated_V
electrical.supply.options.boost_gain ; number? ; - ; [supply] boost_gain
electrical.supply.options.boost_efficiency ; number ; - ; [supply] boost_efficiency
electrical.supply.options.max_strides ; integer ; - ; [supply] max_strides
electrical.supply.options.drift_tolerance_V ; number ; V ; [supply] drift_tolerance_V
electrical.supply.options.rtol ; number ; - ; [supply] rtol
electrical.energy ; object ;  ; energy metrics (eqs. 15, 18, 19)
electrical.energy.<joint>.electrical_energy ; number ; J ; E_elec = ∫p_e dt per stride (eq. 18)
electrical.energy.<joint>.regenerated_energy ; number ; J ; its regenerated part
electrical.energy.<joint>.mechanical_energy ; number ; J ; E_mech = ∫p_m dt at the motor (eq. 15)
electrical.energy.<joint>.joint_work ; number ; J ; net joint work ∫τ_gait·ω_j dt
electrical.energy.<joint>.copper_loss_energy ; number ; J ; ∫R·i² dt
electrical.energy.<joint>.transmission_loss_energy ; number ; J ; gearhead and screw losses
electrical.energy.<joint>.efficiency_factor_loss_energy ; number ; J ; η_me loss
electrical.energy.<joint>.peak_electrical_power ; number ; W ; peak |p_e| (raw, unfiltered)
electrical.energy.<joint>.rms_lossy_motor_torque ; number ; N·m ; RMS τ_mot,loss (the RMS-torque limit
    bounds it)
electrical.energy.<joint>.peak_motor_speed ; number ; rad/s ; peak |ω_mot|
electrical.energy.<joint>.peak_voltage ; number ; V ; peak |u|
electrical.energy.<joint>.rms_current ; number ; A ; RMS current
electrical.energy.<joint>.motor_bookkeeping_error ; number ; J ; motor energy balance residual
electrical.energy.total_electrical_energy ; number ; J ; E_tot = E_knee + E_ankle (eq. 19)
electrical.energy.theoretical_minimum ; number ; J ; net joint work of the stride, both joints
electrical.energy.global_efficiency ; number? ; - ; theoretical minimum / E_tot
electrical.energy.joints ; array ;  ; joints summed
electrical.lock_actuation ; object ;  ; the lock solenoid (same keys as lock_actuation)
electrical.lock_actuation.<joint>.toggles ; integer ; - ; lock solenoid toggles per stride
electrical.lock_actuation.<joint>.energy ; number ; J ; solenoid energy per stride at the coils
electrical.lock_actuation.pulse_energy ; number ; J ; energy of one solenoid pulse (voltage × current ×
    duration)
electrical.lock_actuation.total_toggles ; integer ; - ; toggles per stride, both joints
electrical.lock_actuation.total_energy ; number ; J ; solenoid energy per stride, both joints
electrical.lock_actuation.motor_energy ; number ; J ; the motors' electrical energy per stride it is
    compared with
electrical.lock_actuation.fraction_of_total ; number? ; - ; total_energy / (motor_energy + total_energy)
electrical.lock_actuation.options ; object ;  ; the lock-actuation options used
electrical.lock_actuation.options.pulse_on_every_transition ; boolean ;  ; a pulse on every lock transition
electrical.lock_actuation.options.solenoid ; object ;  ; the solenoid part (mjleg/data/power.toml; ESTIMATE)
electrical.lock_actuation.options.solenoid.name ; string ;  ; part name
electrical.lock_actuation.options.solenoid.pulse_voltage_V ; number ; V ; pulse voltage
electrical.lock_actuation.options.solenoid.pulse_current_A ; number ; A ; pulse current
electrical.lock_actuation.options.solenoid.pulse_duration_s ; number ; s ; pulse duration
electrical.lock_actuation.options.solenoid.source ; string ;  ; where the figures come from
electrical.autonomy ; object ;  ; autonomy per charge (same keys as autonomy)
electrical.autonomy.<mode> ; object ;  ; per supply mode: with or without energy transfer
electrical.autonomy.<mode>.transfer ; boolean ;  ; whether this mode transfers energy between the joints
electrical.autonomy.<mode>.motor_energy ; number? ; J ; battery energy per stride for the motors (supply
    model)
electrical.autonomy.<mode>.lock_energy ; number ; J ; lock solenoid energy per stride at the battery
electrical.autonomy.<mode>.standby_energy ; number ; J ; standby (controller, sensors, idle drivers) energy
    per stride
electrical.autonomy.<mode>.energy_per_stride ; number? ; J ; total battery energy per stride
electrical.autonomy.<mode>.lock_fraction ; number? ; - ; lock_energy / energy_per_stride
electrical.autonomy.<mode>.strides ; number? ; - ; strides per battery charge
electrical.autonomy.<mode>.steps ; number? ; - ; steps per charge (2 per stride)
electrical.autonomy.<mode>.distance_km ; number? ; km ; distance per charge (null without hip progression in
    the gait)
electrical.autonomy.<mode>.walking_hours ; number? ; h ; walking time per charge
electrical.autonomy.<mode>.day_energy ; number? ; J ; battery energy of one day of the usage profile
electrical.autonomy.<mode>.days ; number? ; - ; days of use per charge
electrical.autonomy.usable_energy ; number ; J ; usable battery energy (nominal × DoD × pack efficiency)
electrical.autonomy.usable_energy_Wh ; number ; Wh ; the same in watt-hours
electrical.autonomy.standby_power ; number ; W ; standby power at the pack
electrical.autonomy.stride_period ; number ; s ; stride period
electrical.autonomy.stride_length ; number? ; m ; stride length (null when the gait has no hip progression)
electrical.autonomy.walking_hours_per_day ; number ; h ; walking time per day the usage profile implies
electrical.autonomy.usage_consistent ; boolean ;  ; that walking time fits in the hours worn per day
electrical.autonomy.options ; object ;  ; the autonomy options used
electrical.autonomy.options.stride_length_m ; number? ; m ; stride length override (null: from the gait)
electrical.autonomy.options.battery ; object ;  ; the battery pack (mjleg/data/power.toml; ESTIMATE but the
    voltage)
electrical.autonomy.options.battery.name ; string ;  ; part name
electrical.autonomy.options.battery.nominal_voltage_V ; number ; V ; nominal pack voltage
electrical.autonomy.options.battery.capacity_Ah ; number? ; A·h ; capacity
electrical.autonomy.options.battery.energy_Wh ; number? ; Wh ; energy (given instead of the capacity)
electrical.autonomy.options.battery.usable_depth_of_discharge ; number ; - ; usable depth of discharge
electrical.autonomy.options.battery.pack_efficiency ; number ; - ; pack efficiency
electrical.autonomy.options.battery.source ; string ;  ; where the figures come from
electrical.autonomy.options.standby ; object ;  ; the standby load (ESTIMATE)
electrical.autonomy.options.standby.name ; string ;  ; part name
electrical.autonomy.options.standby.controller_W ; number ; W ; controller power
electrical.autonomy.options.standby.sensors_W ; number ; W ; sensor power
electrical.autonomy.options.standby.idle_drivers_W ; number ; W ; idle motor drivers' power
electrical.autonomy.options.standby.converter_efficiency ; number ; - ; efficiency of the converter feeding
    them
electrical.autonomy.options.standby.source ; string ;  ; where the figures come from
electrical.autonomy.options.usage ; object ;  ; the usage profile (ESTIMATE)
electrical.autonomy.options.usage.steps_per_day ; number ; - ; steps per day
electrical.autonomy.options.usage.worn_hours_per_day ; number ; h ; hours the prosthesis is worn per day
electrical.autonomy.options.usage.source ; string ;  ; where the figures come from
electrical.validity ; object ;  ; results outside the model's validity (same keys as validity)
electrical.validity.valid ; boolean ;  ; no result outside the model's validity
electrical.validity.flags ; array ;  ; the results outside the model's validity (explanation/model.md,
    Validity)
electrical.validity.flags.[].quantity ; string ;  ; what is outside (winding_temperature, bus_power,
    driver_gain, ...)
electrical.validity.flags.[].where ; string ;  ; joint, supply mode or total it concerns
electrical.validity.flags.[].value ; number|string? ; (unit) ; the value ("inf" for a thermal runaway)
electrical.validity.flags.[].limit ; number|string? ; (unit) ; the bound of validity it passes
electrical.validity.flags.[].unit ; string ;  ; unit of value and limit
electrical.validity.flags.[].cause ; string ;  ; why the number is not an answer
validity ; object ;  ; results outside the model's validity
validity.valid ; boolean ;  ; no result outside the model's validity
validity.flags ; array ;  ; the results outside the model's validity (explanation/model.md, Validity)
validity.flags.[].quantity ; string ;  ; what is outside (winding_temperature, bus_power, driver_gain, ...)
validity.flags.[].where ; string ;  ; joint, supply mode or total it concerns
validity.flags.[].value ; number|string? ; (unit) ; the value ("inf" for a thermal runaway)
validity.flags.[].limit ; number|string? ; (unit) ; the bound of validity it passes
validity.flags.[].unit ; string ;  ; unit of value and limit
validity.flags.[].cause ; string ;  ; why the number is not an answer
limits ; object ;  ; the limit set the verdict uses
limits.name ; string ;  ; paper or strict
limits.constraints ; array ;  ; constraint names of the set
limits.relax ; object ;  ; relaxation factor per constraint (≥ 1; empty: none)
limits.supply_voltage_V ; number ; V ; bus voltage limit
feasibility ; object ;  ; the verdict per joint
feasibility.<joint>.feasible ; boolean ;  ; every constraint satisfied, no stride issue and no figure of the
    judged supply mode outside the model's validity
feasibility.<joint>.limits ; string ;  ; limit set
feasibility.<joint>.verdict ; string ;  ; FEASIBLE, or INFEASIBLE: violations, excess
feasibility.<joint>.relax ; object ;  ; relaxation factors applied
feasibility.<joint>.stride_issues ; array ;  ; validity flags that make the stride invalid
    (lock_not_periodic, torque_delivery)
feasibility.<joint>.supply_mode ; string ;  ; the supply mode the verdict judges: supply with transfer
feasibility.<joint>.validity ; array ;  ; this joint's figures of the judged mode outside the model's
    validity (e.g. driver_gain 1.03); any makes the verdict INFEASIBLE
feasibility.<joint>.other_mode_validity ; array ;  ; the same for the supply without transfer: named on the
    verdict's line, not judged
feasibility.<joint>.constraints ; array ;  ; one entry per constraint of the set
feasibility.<joint>.constraints.[].name ; string ;  ; voltage, rms_torque, motor_speed, ...
feasibility.<joint>.constraints.[].value ; number? ; (unit) ; the design's value
feasibility.<joint>.constraints.[].limit ; number? ; (unit) ; the limit after relaxation
feasibility.<joint>.constraints.[].nominal_limit ; number? ; (unit) ; the limit before relaxation
feasibility.<joint>.constraints.[].relaxation ; number ; - ; relaxation factor
feasibility.<joint>.constraints.[].margin ; number? ; (unit) ; limit − value
feasibility.<joint>.constraints.[].relative_margin ; number? ; - ; margin / limit
feasibility.<joint>.constraints.[].excess ; number? ; - ; relative excess value/limit − 1 if > 0
feasibility.<joint>.constraints.[].satisfied ; boolean ;  ; value within the limit
feasibility.<joint>.constraints.[].applies ; boolean ;  ; applies to this design (gearhead limits need a
    gearhead)
feasibility.<joint>.constraints.[].unit ; string ;  ; unit of value, limit and margin
autonomy ; object ;  ; autonomy per battery charge
autonomy.<mode> ; object ;  ; per supply mode: with or without energy transfer
autonomy.<mode>.transfer ; boolean ;  ; whether this mode transfers energy between the joints
autonomy.<mode>.motor_energy ; number? ; J ; battery energy per stride for the motors (supply model)
autonomy.<mode>.lock_energy ; number ; J ; lock solenoid energy per stride at the battery
autonomy.<mode>.standby_energy ; number ; J ; standby (controller, sensors, idle drivers) energy per stride
autonomy.<mode>.energy_per_stride ; number? ; J ; total battery energy per stride
autonomy.<mode>.lock_fraction ; number? ; - ; lock_energy / energy_per_stride
autonomy.<mode>.strides ; number? ; - ; strides per battery charge
autonomy.<mode>.steps ; number? ; - ; steps per charge (2 per stride)
autonomy.<mode>.distance_km ; number? ; km ; distance per charge (null without hip progression in the gait)
autonomy.<mode>.walking_hours ; number? ; h ; walking time per charge
autonomy.<mode>.day_energy ; number? ; J ; battery energy of one day of the usage profile
autonomy.<mode>.days ; number? ; - ; days of use per charge
autonomy.usable_energy ; number ; J ; usable battery energy (nominal × DoD × pack efficiency)
autonomy.usable_energy_Wh ; number ; Wh ; the same in watt-hours
autonomy.standby_power ; number ; W ; standby power at the pack
autonomy.stride_period ; number ; s ; stride period
autonomy.stride_length ; number? ; m ; stride length (null when the gait has no hip progression)
autonomy.walking_hours_per_day ; number ; h ; walking time per day the usage profile implies
autonomy.usage_consistent ; boolean ;  ; that walking time fits in the hours worn per day
autonomy.options ; object ;  ; the autonomy options used
autonomy.options.stride_length_m ; number? ; m ; stride length override (null: from the gait)
autonomy.options.battery ; object ;  ; the battery pack (mjleg/data/power.toml; ESTIMATE but the voltage)
autonomy.options.battery.name ; string ;  ; part name
autonomy.options.battery.nominal_voltage_V ; number ; V ; nominal pack voltage
autonomy.options.battery.capacity_Ah ; number? ; A·h ; capacity
autonomy.options.battery.energy_Wh ; number? ; Wh ; energy (given instead of the capacity)
autonomy.options.battery.usable_depth_of_discharge ; number ; - ; usable depth of discharge
autonomy.options.battery.pack_efficiency ; number ; - ; pack efficiency
autonomy.options.battery.source ; string ;  ; where the figures come from
autonomy.options.standby ; object ;  ; the standby load (ESTIMATE)
autonomy.options.standby.name ; string ;  ; part name
autonomy.options.standby.controller_W ; number ; W ; controller power
autonomy.options.standby.sensors_W ; number ; W ; sensor power
autonomy.options.standby.idle_drivers_W ; number ; W ; idle motor drivers' power
autonomy.options.standby.converter_efficiency ; number ; - ; efficiency of the converter feeding them
autonomy.options.standby.source ; string ;  ; where the figures come from
autonomy.options.usage ; object ;  ; the usage profile (ESTIMATE)
autonomy.options.usage.steps_per_day ; number ; - ; steps per day
autonomy.options.usage.worn_hours_per_day ; number ; h ; hours the prosthesis is worn per day
autonomy.options.usage.source ; string ;  ; where the figures come from
lock_actuation ; object ;  ; lock solenoid energy
lock_actuation.<joint>.toggles ; integer ; - ; lock solenoid toggles per stride
lock_actuation.<joint>.energy ; number ; J ; solenoid energy per stride at the coils
lock_actuation.pulse_energy ; number ; J ; energy of one solenoid pulse (voltage × current × duration)
lock_actuation.total_toggles ; integer ; - ; toggles per stride, both joints
lock_actuation.total_energy ; number ; J ; solenoid energy per stride, both joints
lock_actuation.motor_energy ; number ; J ; the motors' electrical energy per stride it is compared with
lock_actuation.fraction_of_total ; number? ; - ; total_energy / (motor_energy + total_energy)
lock_actuation.options ; object ;  ; the lock-actuation options used
lock_actuation.options.pulse_on_every_transition ; boolean ;  ; a pulse on every lock transition
lock_actuation.options.solenoid ; object ;  ; the solenoid part (mjleg/data/power.toml; ESTIMATE)
lock_actuation.options.solenoid.name ; string ;  ; part name
lock_actuation.options.solenoid.pulse_voltage_V ; number ; V ; pulse voltage
lock_actuation.options.solenoid.pulse_current_A ; number ; A ; pulse current
lock_actuation.options.solenoid.pulse_duration_s ; number ; s ; pulse duration
lock_actuation.options.solenoid.source ; string ;  ; where the figures come from
passive_fallback ; object? ;  ; the stride with the drivers off (null: skipped)
passive_fallback.settings ; object ;  ; fallback settings
passive_fallback.settings.open_damping_ratio ; number ; - ; free rotor's damping ratio (ESTIMATE)
passive_fallback.settings.hold_fraction ; number ; - ; support fraction for the knee to hold
passive_fallback.settings.max_strides ; integer ; - ; strides at most
passive_fallback.settings.periodic_tolerance ; number ; N·m ; periodicity tolerance
passive_fallback.configs ; object ;  ; each joint's configuration
passive_fallback.configs.<joint> ; string ;  ; sea, fss or lps
passive_fallback.<winding> ; object ;  ; open or shorted winding
passive_fallback.<winding>.strides_run ; integer ; - ; strides run
passive_fallback.<winding>.periodicity_residual_Nm ; number ; N·m ; last stride-to-stride change
passive_fallback.<winding>.knee_holds ; boolean? ;  ; the knee holds in early stance
passive_fallback.<winding>.<joint>.rotor_damping ; number ; N·m·s/rad ; damping on the rotor
passive_fallback.<winding>.<joint>.stance_support ; number? ; - ; fraction of the stance torque impulse
    delivered
passive_fallback.<winding>.<joint>.early_stance_support ; number? ; - ; the same, heel contact to the
    loading-response peak (knee)
passive_fallback.<winding>.<joint>.rms_deficit ; number ; N·m ; RMS of gait − delivered torque
passive_fallback.<winding>.<joint>.peak_deficit ; number ; N·m ; peak of gait − delivered torque
passive_fallback.<winding>.<joint>.stance_rms_deficit ; number ; N·m ; RMS deficit over stance
passive_fallback.<winding>.<joint>.peak_delivered_torque ; number ; N·m ; peak delivered torque
passive_fallback.<winding>.<joint>.peak_gait_torque ; number ; N·m ; peak gait torque
passive_fallback.<winding>.<joint>.holds ; boolean? ;  ; knee: holds (null at the ankle)
configuration ; object ;  ; the fully resolved run configuration (reference/configuration.md); --config
    accepts this file to repeat the run
versions ; object ;  ; versions of mjleg (and its code digest mjleg_code) and its libraries
motor_data ; string ;  ; table1 or datasheet: where the paper's three motors' figures came from (the same
    key in every result kind; configuration.motors.data)
"""



def _parse(table: str) -> dict[str, tuple[str, str, str]]:
    """``{path: (type, unit, meaning)}`` of the table (a line starting with spaces continues the previous)."""
    joined: list[str] = []
    for line in table.splitlines():
        if line.startswith(" ") and joined:
            joined[-1] += " " + line.strip()
        else:
            joined.append(line)
    out = {}
    for line in joined:
        path, kind, unit, meaning = (part.strip() for part in line.split(" ; "))
        out[path] = (kind, unit, meaning)
    return out


#: ``path: (type, unit, meaning)``; ``unit`` "-" for dimensionless numbers, "" for non-numbers.
KEYS: dict[str, tuple[str, str, str]] = _parse(TABLE)

#: Keys that may be absent (besides the configuration's keys; a ``<joint>`` itself may be absent).
OPTIONAL = {"design_from_builtin", "input_sha256", "gait.dataset", "electrical.lock_actuation",
            "electrical.autonomy",
            "electrical.supply.<mode>.peak_driver_gain_knee",
            "electrical.supply.<mode>.peak_driver_gain_ankle"}

# AS800 default parameter set (AURORA project airship).
#
# Provenance tags, one per value:
#   P = from the seed paper (Azinheira, de Paiva, Bueno, JGCD 25(6), 2002, Sec. IV)
#   D = derived exactly from other values (geometry, ISA atmosphere, Lamb's spheroid theory)
#   E = engineering estimate; the assumption is written in the note
# The AURORA tables (mass, inertia, aerodynamic coefficients, actuator limits) are not public;
# replace the E values with measured ones if you have them. Derived quantities (buoyancy mass,
# Lamb factors, added masses and inertias, the generalized mass matrix) are computed by
# AirshipParams from these values and are not listed here.
#
# `range: [low, high]` with `why`: the uncertainty of an estimate, drawn uniformly per episode
# by the environments' `randomize=True` (airship_gym.parameters.uncertainty.ParameterDistribution). The
# range of `mass` is of the heaviness (m - m_B) / m_B.
name: AS800
geometry:
  length:       {value: 9.0,   unit: m,        tag: P, note: "hull length"}
  diameter:     {value: 2.25,  unit: m,        tag: P, note: "hull diameter; fineness ratio 4"}
  volume:       {value: 24.0,  unit: m^3,      tag: P, note: "envelope volume (the ellipsoid of L, D has 23.86 m^3)"}
environment:
  rho:          {value: 1.225, unit: kg/m^3,   tag: D, note: "ISA sea level (about 1.145 at the 700 m test site)"}
  g:            {value: 9.80665, unit: m/s^2,  tag: D, note: "standard gravity"}
mass:
  mass:         {value: neutral, unit: kg,     tag: E, note: "neutral buoyancy, m = rho * volume = 29.4 kg; heaviness is a parameter", range: [-0.12, 0.12], why: "heaviness (m - m_B)/m_B: helium purity and superheat, air temperature and payload move the lift by several %; +/-12 % covers the +/-10 % corners"}
  a_x:          {value: 0.0,   unit: m,        tag: E, note: "CG ahead of the CV", range: [-0.05, 0.05], why: "gondola and payload placement along the keel"}
  a_z:          {value: 0.6,   unit: m,        tag: E, note: "CG below the CV (hanging gondola); plausible 0.4-0.8 m; sets both pendulum frequencies", range: [0.5, 0.7], why: "gondola and payload height; covers a_z +/-10 % about 0.6 m (the mismatch corners)"}
  J_x:          {value: 41.0,  unit: kg m^2,   tag: E, note: "roll inertia about the CV: component build-up (helium, 7.7 kg envelope, fins, tail motor, 15.6 kg gondola and engines)", range: [32.0, 50.0], why: "component build-up, +/-22 % (covers the mismatch suite's +/-20 %)"}
  J_y:          {value: 119.0, unit: kg m^2,   tag: E, note: "pitch inertia about the CV, same build-up", range: [93.0, 145.0], why: "component build-up, +/-22 %"}
  J_z:          {value: 92.0,  unit: kg m^2,   tag: E, note: "yaw inertia about the CV, same build-up", range: [72.0, 112.0], why: "component build-up, +/-22 %"}
  J_xz:         {value: 0.0,   unit: kg m^2,   tag: E, note: "product of inertia; build-up gives about 9, 0 keeps the paper's decoupling"}
  L_pdot:       {value: 0.0,   unit: kg m^2,   tag: D, note: "added roll inertia: 0 for the spheroid hull (the fins would add 2-4)"}
aerodynamics:
  C_D0:         {value: 0.045, unit: "-",      tag: E, note: "axial drag on Vol^(2/3): hull, fins, gondola, engines together", range: [0.031, 0.059], why: "drag build-up of a small airship, +/-31 % (the mismatch suite's +/-30 %)"}
  eta_Cdc:      {value: 0.73,  unit: "-",      tag: E, note: "cross-flow drag eta*C_dc: Jorgensen eta = 0.61 at fineness 4 (NASA TR R-474 fit), C_dc = 1.2", range: [0.50, 0.96], why: "cross-flow drag from a fit to other hulls, +/-31 %"}
  eta_k:        {value: 0.8,   unit: "-",      tag: E, note: "hull efficiency on the Munk moment (0.6-1.0 in the literature; 1.0 = potential flow)", range: [0.63, 0.97], why: "Munk efficiency, +/-21 % about 0.8 inside the literature's 0.6-1.0"}
  n_strips:     {value: 8,     unit: "-",      tag: E, note: "Gauss-Legendre stations of the hull cross-flow strip integral"}
fins:
  angles:       {value: [45.0, 135.0, 225.0, 315.0], unit: deg, tag: E, note: "X tail; angle of each fin's span from +y (starboard) towards +z (down)"}
  area:         {value: 0.8,   unit: m^2,      tag: E, note: "each fin: span 0.8 m, chord 1.0 m; typical blimp tail area ratio"}
  x:            {value: -3.6,  unit: m,        tag: E, note: "fin aerodynamic centre, body x"}
  radius:       {value: 1.1,   unit: m,        tag: E, note: "fin aerodynamic centre, distance from the hull axis"}
  lift_slope:   {value: 2.2,   unit: 1/rad,    tag: E, note: "normal-force slope on fin area (low aspect ratio, hull reflection)", range: [2.0, 2.4], why: "low-aspect-ratio fin slope with hull reflection, +/-9 % (fin efficiency carries the rest)"}
  stall_angle:  {value: 25.0,  unit: deg,      tag: E, note: "local incidence where the normal force caps (25-30 deg)"}
  efficiency:   {value: 0.7,   unit: "-",      tag: E, note: "hull interference factor eta_f", range: [0.55, 0.85], why: "hull interference on the fins, +/-21 % (the mismatch suite's +/-20 %)"}
  control_slope: {value: 1.1,  unit: 1/rad,    tag: E, note: "normal-force slope per rad of surface deflection (movable part about 30 % of chord)", range: [1.0, 1.2], why: "movable-surface effectiveness, +/-9 %"}
  max_deflection: {value: 25.0, unit: deg,     tag: E, note: "deflection limit of each surface, -max..+max", why: "standard fin servo travel on a small airship's X tail (no AS800 figure is public); the fins' normal force caps at the stall angle anyway"}
propulsion:
  engine_x:     {value: 0.4,   unit: m,        tag: E, note: "engines on the gondola, body x"}
  engine_y:     {value: 0.65,  unit: m,        tag: E, note: "lateral arm of each engine (starboard +, port -)"}
  engine_z:     {value: 1.3,   unit: m,        tag: E, note: "engines below the CV"}
  thrust_min:   {value: 0.0,   unit: N,        tag: E, note: "least thrust of each engine: 0, the propellers do not reverse", why: "no public source says whether the AS800's propellers reverse; a fixed-pitch propeller on a one-way speed controller does not (a drawn thrust_max scales it with the maximum)"}
  thrust_max:   {value: 25.0,  unit: N,        tag: E, note: "maximum thrust of each engine (thrust is thrust_min..max)", range: [22.0, 27.5], why: "thrust per engine at full speed: propeller and battery state, -12/+10 %"}
  vectoring_min: {value: -90.0, unit: deg,     tag: E, note: "common vectoring angle: 0 forward, +90 up (along -z)", why: "a swivel from straight down to straight up, the estimate of the parameter sheet; no AS800 figure is public (a 5 m research blimp vectors +/-100 deg)"}
  vectoring_max: {value: 90.0, unit: deg,      tag: E, note: "common vectoring angle upper limit", why: "as vectoring_min"}
  tail_x:       {value: -4.5,  unit: m,        tag: E, note: "DC tail motor position, body x (on the hull axis)"}
  tail_thrust_max: {value: 5.0, unit: N,       tag: E, note: "tail motor lateral thrust, -max..+max (+ pushes to starboard; the DC motor reverses)", range: [4.0, 6.0], why: "tail motor thrust, +/-20 %"}
# Named alternatives to the actuator limits above, selected by the environments'
# `actuator_limits` argument (None, the default: the limits above). A variant replaces the
# limits it lists and keeps the others; `value: -thrust_max` is the airship's own maximum,
# negated. They are not airship parameters: AirshipParams.with_actuator_limits applies them.
actuator_limits:
  reversible:
    why: "not the AS800: reversible propellers and a wider swivel, to measure what reversal and wider vectoring are worth (a 5 m research blimp vectors +/-100 deg and reverses its tail motor; other blimp platforms reverse their thrusters)"
    thrust_min:    {value: -thrust_max, unit: N, tag: E, note: "reversible propellers: as much thrust backwards as forwards"}
    vectoring_min: {value: -120.0, unit: deg, tag: E, note: "swivel 30 deg past straight down (beyond the research blimp's 100 deg)"}
    vectoring_max: {value: 120.0,  unit: deg, tag: E, note: "swivel 30 deg past straight up"}
# Actuators as built: first-order lags with rate limits, applied by the environments when
# `actuators` is on (off for the paper's bare-model analysis). All E: hobby-class brushless
# propulsion, a geared vectoring servo and standard fin servos of a 9 m airship.
actuators:
  engine_tau:     {value: 0.3,   unit: s,     tag: E, note: "propeller speed lag of a 25 N brushless engine (the thrust lag of the parameter sheet)"}
  engine_rate:    {value: 1.0,   unit: 1/s,   tag: E, note: "propeller speed rate limit, fraction of full speed per second (stop to full in 1 s)"}
  vectoring_tau:  {value: 0.15,  unit: s,     tag: E, note: "vectoring servo lag (a geared servo turning both engines on one shaft)"}
  vectoring_rate: {value: 90.0,  unit: deg/s, tag: E, note: "vectoring rate limit (the parameter sheet's 90 deg/s)"}
  fin_tau:        {value: 0.1,   unit: s,     tag: E, note: "fin servo lag"}
  fin_rate:       {value: 100.0, unit: deg/s, tag: E, note: "fin servo rate limit under load (a standard servo turns 60 deg in 0.2 s unloaded)"}
  tail_tau:       {value: 0.2,   unit: s,     tag: E, note: "DC tail motor lag; no rate limit"}
# Sensors as built: white noise on each observed quantity (standard deviations), applied when
# `sensor_noise` is on. All E.
sensors:
  position_horizontal: {value: 0.3,  unit: m,     tag: E, note: "GNSS horizontal position (SBAS/DGPS class, filtered with the INS)"}
  position_vertical:   {value: 0.5,  unit: m,     tag: E, note: "vertical position (GNSS with a barometric altimeter)"}
  velocity:            {value: 0.05, unit: m/s,   tag: E, note: "INS velocity, each axis"}
  attitude:            {value: 0.2,  unit: deg,   tag: E, note: "roll and pitch from the AHRS"}
  rates:               {value: 0.3,  unit: deg/s, tag: E, note: "gyros, each axis (MEMS rate noise at 10 Hz)"}
  airspeed:            {value: 0.2,  unit: m/s,   tag: E, note: "air data (multi-hole probe), each body axis; poor at low airspeed"}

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
name: AS800
geometry:
  length:       {value: 9.0,   unit: m,        tag: P, note: "hull length"}
  diameter:     {value: 2.25,  unit: m,        tag: P, note: "hull diameter; fineness ratio 4"}
  volume:       {value: 24.0,  unit: m^3,      tag: P, note: "envelope volume (the ellipsoid of L, D has 23.86 m^3)"}
environment:
  rho:          {value: 1.225, unit: kg/m^3,   tag: D, note: "ISA sea level (about 1.145 at the 700 m test site)"}
  g:            {value: 9.80665, unit: m/s^2,  tag: D, note: "standard gravity"}
mass:
  mass:         {value: neutral, unit: kg,     tag: E, note: "neutral buoyancy, m = rho * volume = 29.4 kg; heaviness is a parameter"}
  a_x:          {value: 0.0,   unit: m,        tag: E, note: "CG ahead of the CV"}
  a_z:          {value: 0.6,   unit: m,        tag: E, note: "CG below the CV (hanging gondola); plausible 0.4-0.8 m; sets both pendulum frequencies"}
  J_x:          {value: 41.0,  unit: kg m^2,   tag: E, note: "roll inertia about the CV: component build-up (helium, 7.7 kg envelope, fins, tail motor, 15.6 kg gondola and engines)"}
  J_y:          {value: 119.0, unit: kg m^2,   tag: E, note: "pitch inertia about the CV, same build-up"}
  J_z:          {value: 92.0,  unit: kg m^2,   tag: E, note: "yaw inertia about the CV, same build-up"}
  J_xz:         {value: 0.0,   unit: kg m^2,   tag: E, note: "product of inertia; build-up gives about 9, 0 keeps the paper's decoupling"}
  L_pdot:       {value: 0.0,   unit: kg m^2,   tag: D, note: "added roll inertia: 0 for the spheroid hull (the fins would add 2-4)"}
aerodynamics:
  C_D0:         {value: 0.045, unit: "-",      tag: E, note: "axial drag on Vol^(2/3): hull, fins, gondola, engines together"}
  eta_Cdc:      {value: 0.73,  unit: "-",      tag: E, note: "cross-flow drag eta*C_dc: Jorgensen eta = 0.61 at fineness 4 (NASA TR R-474 fit), C_dc = 1.2"}
  eta_k:        {value: 0.8,   unit: "-",      tag: E, note: "hull efficiency on the Munk moment (0.6-1.0 in the literature; 1.0 = potential flow)"}
  n_strips:     {value: 8,     unit: "-",      tag: E, note: "Gauss-Legendre stations of the hull cross-flow strip integral"}
fins:
  angles:       {value: [45.0, 135.0, 225.0, 315.0], unit: deg, tag: E, note: "X tail; angle of each fin's span from +y (starboard) towards +z (down)"}
  area:         {value: 0.8,   unit: m^2,      tag: E, note: "each fin: span 0.8 m, chord 1.0 m; typical blimp tail area ratio"}
  x:            {value: -3.6,  unit: m,        tag: E, note: "fin aerodynamic centre, body x"}
  radius:       {value: 1.1,   unit: m,        tag: E, note: "fin aerodynamic centre, distance from the hull axis"}
  lift_slope:   {value: 2.2,   unit: 1/rad,    tag: E, note: "normal-force slope on fin area (low aspect ratio, hull reflection)"}
  stall_angle:  {value: 25.0,  unit: deg,      tag: E, note: "local incidence where the normal force caps (25-30 deg)"}
  efficiency:   {value: 0.7,   unit: "-",      tag: E, note: "hull interference factor eta_f"}
  control_slope: {value: 1.1,  unit: 1/rad,    tag: E, note: "normal-force slope per rad of surface deflection (movable part about 30 % of chord)"}
  max_deflection: {value: 25.0, unit: deg,     tag: E, note: "deflection limit of each surface"}
propulsion:
  engine_x:     {value: 0.4,   unit: m,        tag: E, note: "engines on the gondola, body x"}
  engine_y:     {value: 0.65,  unit: m,        tag: E, note: "lateral arm of each engine (starboard +, port -)"}
  engine_z:     {value: 1.3,   unit: m,        tag: E, note: "engines below the CV"}
  thrust_max:   {value: 25.0,  unit: N,        tag: E, note: "maximum thrust of each engine (thrust is 0..max, not reversible)"}
  vectoring_min: {value: -90.0, unit: deg,     tag: E, note: "common vectoring angle: 0 forward, +90 up (along -z)"}
  vectoring_max: {value: 90.0, unit: deg,      tag: E, note: "common vectoring angle upper limit"}
  tail_x:       {value: -4.5,  unit: m,        tag: E, note: "DC tail motor position, body x (on the hull axis)"}
  tail_thrust_max: {value: 5.0, unit: N,       tag: E, note: "tail motor lateral thrust, -max..+max (+ pushes to starboard)"}

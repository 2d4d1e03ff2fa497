# Navig8 airframe: paper Table 3 (Taherinezhad & Ramirez-Serrano, Aerospace 2023, 10, 843)
# plus the choices design.md §3.1 makes where the paper is silent.
# Frames: body B is forward-left-up (design.md §2). Every entry: value, unit, source.
# Both processes read this file: the plant as its physics, the autopilot as its model.
mass:            {value: 5.0,     unit: kg,        source: "Table 3"}
gravity:         {value: 9.81,    unit: m/s^2,     source: "Table 3"}
air_density:     {value: 1.225,   unit: kg/m^3,    source: "Table 3"}
# rotor positions in B: left main p1 = (a, b, c), right main p3 = (a, -b, c), tail p2 = (d, 0, e)
a:               {value: 0.0,     unit: m,         source: "Table 3"}
b:               {value: 0.26,    unit: m,         source: "Table 3"}
c:               {value: 0.05,    unit: m,         source: "Table 3"}
d:               {value: -0.57,   unit: m,         source: "Table 3"}
e:               {value: 0.008,   unit: m,         source: "Table 3"}
C_T_main:        {value: 0.002,   unit: "-",       source: "Table 3 (C_T1 = C_T3)"}
C_To_main:       {value: 0.001,   unit: "-",       source: "Table 3 (C_To1 = C_To3)"}
C_T_tail:        {value: 0.001,   unit: "-",       source: "Table 3 (C_T2)"}
C_To_tail:       {value: 0.0005,  unit: "-",       source: "Table 3 (C_To2)"}
A_main:          {value: 0.0164,  unit: m^2,       source: "Table 3 (A1 = A3, 'footprint area')"}
A_tail:          {value: 0.002,   unit: m^2,       source: "Table 3 (A2)"}
r_main:          {value: 0.23,    unit: m,         source: "Table 3 (r1 = r3)"}
r_tail:          {value: 0.098,   unit: m,         source: "Table 3 (r2)"}
Ixx:             {value: 0.0667,  unit: kg*m^2,    source: "Table 3"}
Iyy:             {value: 0.1492,  unit: kg*m^2,    source: "Table 3"}
Izz:             {value: 0.2019,  unit: kg*m^2,    source: "Table 3"}
Ixz:             {value: -0.0147, unit: kg*m^2,    source: "Table 3; enters I as -Ixz off-diagonal (design.md §3.4)"}
dihedral:        {value: 10.0,    unit: deg,       source: "design.md §3.1 (paper gives none)"}
omega_main_max:  {value: 7000.0,  unit: rad/s,     source: "design.md §3.1 (thrust-to-weight ~2.1)"}
omega_tail_max:  {value: 30000.0, unit: rad/s,     source: "design.md §3.1 (tail carries the pitch trim, §4.6)"}
tilt_max:        {value: 90.0,    unit: deg,       source: "design.md §3.1 (alpha in [-tilt_max, +tilt_max])"}
motor_tau:       {value: 0.03,    unit: s,         source: "design.md §3.1 (first-order motor time constant)"}
servo_tau:       {value: 0.04,    unit: s,         source: "design.md §3.1 (tilt servo time constant)"}
servo_rate_max:  {value: 5.0,     unit: rad/s,     source: "design.md §3.1 (tilt servo rate limit)"}
tail_reversible: {value: true,    unit: bool,      source: "design.md §3.1 (variable-pitch tail: signed thrust)"}
# Variable-pitch blades (design.md §3.8): blade-element momentum theory in hover (Leishman,
# Principles of Helicopter Aerodynamics ch. 2-3; Cutler & How, J. Dyn. Sys. Meas. Control 137, 2015).
# The nominal pitch beta0 and the profile drag are not entries: they are solved from Table 3's
# C_T and C_To, so that the paper's blade is exactly Table 3 (autopilot/model/rotor.py).
blades_main:     {value: 2,       unit: "-",       source: "design.md §3.8 (assumed: two-bladed rotors, paper gives none)"}
chord_main:      {value: 0.025,   unit: m,         source: "design.md §3.8 (assumed; solidity 0.069 with r_main)"}
blades_tail:     {value: 2,       unit: "-",       source: "design.md §3.8 (assumed)"}
chord_tail:      {value: 0.012,   unit: m,         source: "design.md §3.8 (assumed; solidity 0.078 with r_tail)"}
lift_slope:      {value: 5.7,     unit: 1/rad,     source: "design.md §3.8 (Leishman ch. 2: thin aerofoil, finite-span corrected)"}
stall_aoa:       {value: 12.0,    unit: deg,       source: "design.md §3.8 (Leishman ch. 7: blade angle of attack at stall, low Re)"}
pitch_min_main:  {value: -10.0,   unit: deg,       source: "design.md §3.8 (typical collective range -10..+20 deg)"}
pitch_max_main:  {value: 20.0,    unit: deg,       source: "design.md §3.8"}
pitch_min_tail:  {value: -20.0,   unit: deg,       source: "design.md §3.8 (symmetric: the tail's reverse thrust)"}
pitch_max_tail:  {value: 20.0,    unit: deg,       source: "design.md §3.8"}
pitch_tau:       {value: 0.015,   unit: s,         source: "design.md §3.8 (hobby collective servo, 10-20 ms)"}
pitch_rate_max:  {value: 8.0,     unit: rad/s,     source: "design.md §3.8 (hobby collective servo, 5-10 rad/s)"}

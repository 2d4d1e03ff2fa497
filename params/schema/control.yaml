# Navig8 flight-control parameters (design.md §4; paper Table 2 defaults).
# Format: see autopilot/params/store.py. Mapped to ControlGains in autopilot/control/controller.py
# (ControlGains.from_params: the one place where deg -> rad and flags -> bool happen).
group: control
params:
  # --- attitude INDI (design.md §4.2): cascade reading of Table 2 -----------------------------
  NI_ATT_R_P:
    default: 8.0
    min: 0.0
    max: 50.0
    unit: 1/s
    description: >-
      Roll angle P gain (angle error -> Euler-rate setpoint). Paper Table 2 has 2.9, which with
      the rate gain 16 leaves the roll loop a slow pole at 3.8 rad/s; 8 puts it at 11.3 rad/s,
      damping 0.71, fast enough to actuate the INDI lateral loop (docs/decisions.md).
  NI_ATT_R_D:
    default: 16.0
    min: 0.0
    max: 200.0
    unit: 1/s
    description: Roll rate gain (Euler-rate error -> angular acceleration), paper Table 2.
  NI_ATT_P_P:
    default: 6.0
    min: 0.0
    max: 50.0
    unit: 1/s
    description: >-
      Pitch angle P gain (angle error -> Euler-rate setpoint). Paper Table 2 has 2, which with
      the rate gain 13.3 leaves the pitch loop at 5.2 rad/s, damping 1.29; 6 puts it at 8.9 rad/s,
      damping 0.75, and halves the pitch error a lagging tilt servo leaves (servo tau x3: theta
      2.6x nominal with 2, 1.7x with 6; docs/decisions.md).
  NI_ATT_P_D:
    default: 13.3
    min: 0.0
    max: 200.0
    unit: 1/s
    description: Pitch rate gain (Euler-rate error -> angular acceleration), paper Table 2.
  NI_ATT_Y_P:
    default: 4.8
    min: 0.0
    max: 50.0
    unit: 1/s
    description: Yaw angle P gain (angle error -> Euler-rate setpoint), paper Table 2.
  NI_ATT_Y_D:
    default: 16.0
    min: 0.0
    max: 200.0
    unit: 1/s
    description: Yaw rate gain (Euler-rate error -> angular acceleration), paper Table 2.
  NI_THETA_MAX:
    default: 83.0
    min: 0.0
    max: 89.0
    unit: deg
    description: Cap on the commanded pitch |theta_d| (never above the airframe tilt_max either). Holding theta needs a tilt of about -theta (-89 deg at theta = 1.46 rad on the full plant); measured with the default limits, 1.45 rad (83 deg) holds and 1.46 saturates the tilt.
  # --- position INDI for x and z (design.md §4.3) -----------------------------------------------
  NI_POS_X_P:
    default: 3.1
    min: 0.0
    max: 50.0
    unit: 1/s^2
    description: x position P gain (parallel PID), paper Table 2.
  NI_POS_X_I:
    default: 0.1
    min: 0.0
    max: 50.0
    unit: 1/s^3
    description: x position I gain, paper Table 2.
  NI_POS_X_D:
    default: 2.7
    min: 0.0
    max: 50.0
    unit: 1/s
    description: x velocity D gain, paper Table 2.
  NI_POS_Z_P:
    default: 5.3
    min: 0.0
    max: 50.0
    unit: 1/s^2
    description: z position P gain (parallel PID), paper Table 2.
  NI_POS_Z_I:
    default: 1.0
    min: 0.0
    max: 50.0
    unit: 1/s^3
    description: z position I gain, paper Table 2.
  NI_POS_Z_D:
    default: 2.9
    min: 0.0
    max: 50.0
    unit: 1/s
    description: z velocity D gain, paper Table 2.
  NI_POS_I_LIM:
    default: 2.0
    min: 0.0
    max: 20.0
    unit: m/s^2
    description: Anti-windup clamp on each position integrator term K_I*integral(e); integration also stops while allocation saturates.
  NI_POS_G_DAMP:
    default: 0.005
    min: 0.0
    max: 1.0
    unit: "-"
    description: Damping lambda*m^2 of the position-INDI G inverse, adj(G)det/(det^2+lambda^2); guards det G = 0 near psi = +-90 deg.
  NI_POS_FRAME:
    default: 1
    min: 0
    max: 1
    unit: enum
    type: int
    values: {0: "world frame (paper: x by X/Z, y by roll; singular at psi = +-90 deg)", 1: "heading frame (x/y pseudo-controls rotated by -psi; regular at every heading)"}
    description: >-
      Frame in which the x/y position loops are inverted (beyond the paper when 1). Default 1: in the
      world frame the x loop (by X) and the y loop (by roll) are coupled by tan^2(psi) and their
      independent increments diverge past psi = 45 deg (the paper path reaches 57 deg) unless the
      y loop is slow.
  # --- lateral loop (design.md §4.4, §4.7) -------------------------------------------------------
  NI_LAT_Y_P:
    default: 0.9
    min: 0.001
    max: 50.0
    unit: 1/s^2
    description: y position P gain k_p of the lateral NDI (also defines P of Eq. 41), paper Table 2.
  NI_LAT_Y_D:
    default: 1.4
    min: 0.001
    max: 50.0
    unit: 1/s
    description: y velocity D gain k_d of the lateral NDI (also defines P of Eq. 41), paper Table 2.
  NI_LAT_INDI_P:
    default: 9.0
    min: 0.001
    max: 50.0
    unit: 1/s^2
    description: >-
      y position P gain of the INDI lateral law (NI_LAT_LAW = 1; also defines P of Eq. 41 then).
      With NI_LAT_INDI_D: natural frequency 3 rad/s, damping 0.7, a quarter of the roll loop's;
      stiff against the EKF's low-frequency lateral acceleration error (docs/decisions.md).
  NI_LAT_INDI_D:
    default: 4.2
    min: 0.001
    max: 50.0
    unit: 1/s
    description: y velocity D gain of the INDI lateral law (NI_LAT_LAW = 1; also defines P of Eq. 41 then).
  NI_LAT_LAW:
    default: 1
    min: 0
    max: 1
    unit: enum
    type: int
    values: {0: "NDI (paper Eq. 28-32)", 1: "INDI, u_y = sin(phi_f) + (v - ydd_f)/g (beyond the paper)"}
    description: >-
      Lateral inversion law. Default INDI (design.md §4.7, measured in-process on the paper path
      in paper wind with the EKF: y RMSE 1.07 cm against 2.11 cm for the paper's NDI with the
      network, both with Table 2 gains; 0.46 cm with NI_LAT_INDI_P/D and NI_ATT_R_P 8). 0
      reproduces the paper's NDI + sigma-pi law (with NI_LAT_Y_P/D).
  NI_LAT_YMODEL:
    default: 1
    min: 0
    max: 1
    unit: bool
    type: int
    values: {0: "f as the paper (side force dropped)", 1: "modelled dihedral side force Y included in f"}
    description: Include the actuator model's side force Y = k_T sin(gamma)(u3 - u1) in the lateral NDI's f (beyond the paper; removes the trim-roll offset).
  NI_LAT_RM_W:
    default: 0.0
    min: 0.0
    max: 50.0
    unit: rad/s
    description: Natural frequency of the lateral second-order reference model driven by y_d; 0 = pass-through of y_d and its derivatives.
  NI_LAT_RM_Z:
    default: 1.0
    min: 0.1
    max: 5.0
    unit: "-"
    description: Damping ratio of the lateral reference model.
  NI_PHI_MAX:
    default: 45.0
    min: 1.0
    max: 89.0
    unit: deg
    description: Limit on the roll command |phi_d| made by the lateral loop.
  # --- sigma-pi network (design.md §4.4-4.5) ------------------------------------------------------
  NI_NN_EN:
    default: 0
    min: 0
    max: 1
    unit: bool
    type: int
    values: {0: "off (v_ad = 0)", 1: "on"}
    description: >-
      Sigma-pi adaptive network switch. Off by default: under the default INDI lateral law it
      buys nothing (paper path in wind y 1.07 cm on, 1.13 cm off) and it limit-cycles on
      aggressive lateral moves (3 m sidestep in 2.5 s, y RMSE 0.58 m on, 0.09 m off). The paper's
      configuration (NDI law with the network, Table 2 gains) is params/paper-table2.yaml.
  NI_NN_GAMMA:
    default: 5.0
    min: 0.0
    max: 1000.0
    unit: "-"
    description: Network learning rate Gamma of the update law.
  NI_NN_E0:
    default: 0.0001
    min: 0.0
    max: 1.0
    unit: m^2
    description: Dead zone on eps'P eps below which the weights do not move.
  NI_NN_KAPPA:
    default: 0.01
    min: 0.0
    max: 10.0
    unit: "-"
    description: e-modification gain kappa of the update law.
  NI_NN_WMAX:
    default: 50.0
    min: 0.0
    max: 10000.0
    unit: "-"
    description: Bound on the weight norm |W| (projection after each update).
  NI_NN_VMAX:
    default: 3.0
    min: 0.0
    max: 20.0
    unit: m/s^2
    description: Bound on the network output |v_ad|.
  NI_NN_BIAS:
    default: 1
    min: 0
    max: 1
    unit: bool
    type: int
    values: {0: "c3 = (x0, y0, z0) as printed", 1: "c3 = (x0, y0, z0, 1)"}
    description: Append a constant 1 to the network input c3 (beta no longer vanishes at the origin).
  NI_NN_NORM:
    default: 0
    min: 0
    max: 1
    unit: bool
    type: int
    values: {0: "unnormalised (as the paper)", 1: "divide the update by 1 + beta'beta"}
    description: Normalised network update.
  # --- INDI filter (design.md §4.2) ---------------------------------------------------------------
  NI_FILT_HZ:
    default: 10.0
    min: 0.5
    max: 200.0
    unit: Hz
    description: Cut-off of the second-order Butterworth low-pass applied alike to the gyro, the accelerometer and the actuator-model moments and forces (must be below half the loop rate).
    check: NI_FILT_HZ < 0.5 * LOOP_HZ
  NI_FILT_SYNC:
    default: 0
    min: 0
    max: 1
    unit: enum
    type: int
    values: {0: "tau_0 = latest filtered model output", 1: "tau_0 = mean of the last two filtered outputs (the instant of the differentiated gyro)"}
    description: Which filtered actuator-model sample pairs with the differentiated gyro in the INDI increment.
  # --- actuator feedback (design.md §4.2) -----------------------------------------------------
  NI_ACT_FB:
    default: 0
    min: 0
    max: 1
    unit: enum
    type: int
    values: {0: "modelled: first-order model of the commands (the paper's form)", 1: "measured: the ESCs' rotor speeds and the servos' tilts (model fallback when stale)"}
    description: Where the INDI loops take the actuator state (tau_0, u_0) from. Measured feedback falls back to the model, counted and reported, whenever no sample younger than NI_ACT_FB_TMO has arrived.
  NI_ACT_FB_TMO:
    default: 0.005
    min: 0.0
    max: 0.1
    unit: s
    description: Largest age of an actuator measurement (ESC_STATUS, ACTUATOR_OUTPUT_STATUS) that NI_ACT_FB = 1 uses; older or missing, the step falls back to the model. The default takes only the sample of the step itself.
  NI_ACT_ID:
    default: 1
    min: 0
    max: 1
    unit: bool
    type: int
    values: {0: "the airframe's time constants", 1: "identified from the actuator telemetry when they differ"}
    description: Identify the motor and servo time constants online from the ESC and servo telemetry (least squares on the first-order lag) and let the INDI actuator model take an identified one that differs from the model's by more than NI_ACT_ID_TOL. Without telemetry the airframe's values stay.
  NI_ACT_ID_TOL:
    default: 0.25
    min: 0.0
    max: 10.0
    unit: "-"
    description: Relative difference between the identified and the modelled actuator time constant beyond which the model takes the identified one (NI_ACT_ID = 1).
  # --- allocation (design.md §4.1) ----------------------------------------------------------------
  NI_AL_W_ATT:
    default: 10000.0
    min: 1.0
    max: 1000000.0
    unit: "-"
    description: Weight of the moment rows L, M, N relative to the force rows X, Z in the saturated (bounded WLS) allocation; attitude first.
  NI_AL_W_XTILT:
    default: 0.05
    min: 1.0e-4
    max: 1.0
    unit: "-"
    description: >-
      With a stuck tilt (design.md §5.4): weight of the X force row relative to the others in the
      allocation's WLS, where four signals meet five demands. Small: the moments and Z are met
      first and X is the demand given up (then asked of the pitch attitude); 1 weighs X as the rest.
  NI_AL_WMIN:
    default: 0.1
    min: 0.0
    max: 0.9
    unit: "-"
    description: Minimum main-rotor vertical thrust component, as a rotor-speed fraction of omega_main_max (u1, u3 >= (frac*omega_max)^2).
  NI_AL_TAIL_REV:
    default: 1
    min: 0
    max: 1
    unit: bool
    type: int
    values: {0: "non-reversible tail (T2 >= 0)", 1: "reversible if the airframe's tail is"}
    description: Allow negative tail thrust in allocation (only when the airframe tail_reversible is true).
  # --- blade pitch: allocation over the eight signals (design.md §4.8) ----------------------------
  NI_ALLOC_MODE:
    default: 0
    min: 0
    max: 2
    unit: enum
    type: int
    values: {0: "rotor speed only, blades at their nominal pitch (the paper)", 1: "blade pitch only, rotors at a governed speed (the paper's option ii)", 2: "speed and pitch together: pitch for the fast part, speed to keep the blade at its nominal pitch (option iii)"}
    description: How each rotor's thrust is split between rotor speed and blade pitch. Safe to change in flight (PARAM_SET) - the switch is bumpless, the pitch being set against the modelled rotor speed.
  NI_VPP_GOV:
    default: 0.75
    min: 0.3
    max: 1.0
    unit: "-"
    description: Governed main-rotor speed of NI_ALLOC_MODE 1, as a fraction of omega_main_max.
  NI_VPP_GOV_T:
    default: 0.4
    min: 0.05
    max: 1.0
    unit: "-"
    description: Governed tail-rotor speed of NI_ALLOC_MODE 1, as a fraction of omega_tail_max.
  NI_VPP_TMIN:
    default: 0.2
    min: 0.0
    max: 1.0
    unit: "-"
    description: Least tail-rotor speed of NI_ALLOC_MODE 2, as a fraction of omega_tail_max (the tail turns one way and reverses its thrust by pitch).

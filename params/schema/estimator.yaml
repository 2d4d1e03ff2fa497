# Navig8 EKF (autopilot/estimation/ekf.py, design.md §5). Noise defaults match params/sim.yaml `sensors`.
group: estimator
params:
  EKF_GYR_NOISE:
    default: 0.003
    min: 1.0e-6
    max: 1.0
    unit: rad/s
    reboot_required: true
    description: Gyro white noise, 1 sigma per IMU sample (process noise Q_theta = (sigma dt)^2).
  EKF_ACC_NOISE:
    default: 0.03
    min: 1.0e-5
    max: 10.0
    unit: m/s^2
    reboot_required: true
    description: Accelerometer white noise, 1 sigma per IMU sample (Q_v = (sigma dt)^2).
  EKF_GYR_BRW:
    default: 1.0e-4
    min: 1.0e-9
    max: 0.1
    unit: rad/s/sqrt(s)
    reboot_required: true
    description: Gyro bias random walk density (Q_bg = sigma^2 dt).
  EKF_ACC_BRW:
    default: 1.0e-3
    min: 1.0e-9
    max: 1.0
    unit: m/s^2/sqrt(s)
    reboot_required: true
    description: Accelerometer bias random walk density (Q_ba = sigma^2 dt).
  EKF_FIX_NOISE:
    default: 0.01
    min: 1.0e-5
    max: 100.0
    unit: m
    reboot_required: true
    description: Position fix noise floor per axis, 1 sigma; R = max(fix var_m2, this squared).
  EKF_MAG_NOISE:
    default: 0.003
    min: 1.0e-6
    max: 1.0
    unit: gauss
    reboot_required: true
    description: Magnetometer white noise per axis, 1 sigma (3-axis field update).
  EKF_BARO_NOISE:
    default: 0.1
    min: 1.0e-4
    max: 100.0
    unit: m
    reboot_required: true
    description: Barometer altitude noise, 1 sigma.
  EKF_BARO_DRIFT:
    default: 0.002
    min: 0.0
    max: 1.0
    unit: m/sqrt(s)
    reboot_required: true
    description: Random walk of the barometer offset (its scalar offset estimator).
  EKF_BARO_P0:
    default: 1.0
    min: 1.0e-4
    max: 1000.0
    unit: m
    reboot_required: true
    description: Initial 1 sigma of the barometer offset.
  EKF_BARO_MODE:
    default: 1
    min: 0
    max: 2
    unit: "-"
    reboot_required: true
    type: int
    values: {0: "off", 1: "fallback: learn offset while fixes are fused, fuse when the fix is starved", 2: "always fuse"}
    description: How the barometer is used.
  EKF_FIX_GATE:
    default: 0.9999
    min: 0.5
    max: 0.999999
    unit: "-"
    reboot_required: true
    description: Chi-square gate probability of the position fix innovation (3 DOF).
  EKF_MAG_GATE:
    default: 0.9999
    min: 0.5
    max: 0.999999
    unit: "-"
    reboot_required: true
    description: Chi-square gate probability of the magnetometer innovation (3 DOF).
  EKF_BARO_GATE:
    default: 0.9999
    min: 0.5
    max: 0.999999
    unit: "-"
    reboot_required: true
    description: Chi-square gate probability of the barometer innovation (1 DOF).
  EKF_HORIZON:
    default: 0.02
    min: 0.0
    max: 0.5
    unit: s
    reboot_required: true
    description: Fusion horizon (delay of the filter behind the newest IMU sample) at start; >= the largest sensor latency. It grows to the measured delay up to EKF_HORIZON_MAX.
  EKF_HORIZON_MAX:
    default: 0.2
    min: 0.0
    max: 0.5
    unit: s
    reboot_required: true
    description: Largest fusion horizon. A measurement arriving older than the horizon grows the horizon to its measured delay, up to this bound (a value <= EKF_HORIZON keeps the horizon fixed); older ones are dropped, counted and reported.
  EKF_IMU_TOUT:
    default: 0.05
    min: 0.001
    max: 10.0
    unit: s
    reboot_required: true
    description: Starved if no IMU sample for this long (measured on the other sensors' stamps).
  EKF_FIX_TOUT:
    default: 0.5
    min: 0.01
    max: 60.0
    unit: s
    reboot_required: true
    description: Starved if no position fix accepted for this long.
  EKF_DIV_POS_SD:
    default: 1.0
    min: 0.001
    max: 1000.0
    unit: m
    reboot_required: true
    description: Diverged if any position 1 sigma exceeds this while fixes are expected.
  EKF_DIV_ATT_SD:
    default: 0.2
    min: 0.001
    max: 3.2
    unit: rad
    reboot_required: true
    description: Diverged if any attitude error 1 sigma exceeds this.
  EKF_DIV_REJECT:
    default: 10
    min: 1
    max: 1000
    unit: "-"
    reboot_required: true
    type: int
    description: Diverged after this many consecutive gate rejections of the fix (and of the magnetometer when EKF_SNS_ISO = 0; with it, the magnetometer's rejections are its own).
  EKF_DIV_RESETS:
    default: 3
    min: 0
    max: 1000
    unit: "-"
    reboot_required: true
    type: int
    description: Diverged while this many position or height resets fall within EKF_DIV_RST_T (0 = off).
  EKF_DIV_RST_T:
    default: 10.0
    min: 0.1
    max: 600.0
    unit: s
    reboot_required: true
    description: Window of the reset-rate divergence test (EKF_DIV_RESETS).
  EKF_DIV_NIS:
    default: 4.0
    min: 1.0
    max: 1000.0
    unit: "-"
    reboot_required: true
    description: Diverged if the fix's (and, when EKF_SNS_ISO = 0, the magnetometer's) running-average NIS exceeds this many times its DOF.
  EKF_NIS_WINDOW:
    default: 50
    min: 1
    max: 100000
    unit: samples
    reboot_required: true
    type: int
    description: Length of the exponential running average of each sensor's NIS.
  EKF_ALIGN_TIME:
    default: 1.0
    min: 0.05
    max: 60.0
    unit: s
    reboot_required: true
    description: Stationary alignment time (gyro bias mean, TRIAD attitude).
  EKF_P0_POS:
    default: 0.1
    min: 1.0e-4
    max: 1000.0
    unit: m
    reboot_required: true
    description: Initial position 1 sigma.
  EKF_P0_VEL:
    default: 0.05
    min: 1.0e-4
    max: 100.0
    unit: m/s
    reboot_required: true
    description: Initial velocity 1 sigma.
  EKF_P0_ATT:
    default: 0.02
    min: 1.0e-5
    max: 3.2
    unit: rad
    reboot_required: true
    description: Initial attitude 1 sigma (initialise) or heading 1 sigma (alignment).
  EKF_P0_GBIAS:
    default: 0.01
    min: 1.0e-6
    max: 1.0
    unit: rad/s
    reboot_required: true
    description: Initial gyro bias 1 sigma (initialise without alignment).
  EKF_P0_ABIAS:
    default: 0.05
    min: 1.0e-6
    max: 10.0
    unit: m/s^2
    reboot_required: true
    description: Initial accelerometer bias 1 sigma.
  EKF_FIX_RESET:
    default: 1
    min: 0
    max: 1
    unit: "-"
    reboot_required: true
    type: int
    values: {0: "never", 1: "reset position to the fix"}
    description: After EKF_DIV_REJECT consecutive fix rejections spanning EKF_FIX_TOUT, reset position to the fix and re-open the velocity and accel-bias uncertainty.
  EKF_SNS_ISO:
    default: 1
    min: 0
    max: 1
    unit: "-"
    type: int
    reboot_required: true
    values: {0: "off", 1: "noise scale and isolation of the magnetometer and the barometer"}
    description: Per-sensor consistency (design.md §5.3) of the magnetometer and the barometer, the aiding sensors beside the fix. A sensor noisier than its model is fused with its noise scaled to its innovations; one past EKF_SNS_FAIL, or silent for EKF_SNS_TOUT, is declared failed and no longer fused, and its rejections are not the estimator's divergence.
  EKF_SNS_FAIL:
    default: 20.0
    min: 2.0
    max: 1.0e6
    unit: "-"
    reboot_required: true
    description: A magnetometer or barometer whose innovations say its noise is this many times its model (1 sigma) is failed (garbage) and no longer fused.
  EKF_SNS_TOUT:
    default: 0.5
    min: 0.0
    max: 60.0
    unit: s
    reboot_required: true
    description: A magnetometer or barometer silent this long is failed (off); 0 never.
  EKF_EVP_JMP:
    default: 10.0
    min: 0.0
    max: 1.0e4
    unit: "-"
    reboot_required: true
    description: "Re-anchoring of the position fix (design.md §5.3). A fix whose innovation steps, from an accepted fix to the next, this many sigma (the square root of its NIS) and then stays put for EKF_EVP_JMP_N samples, while the IMU-propagated state and the barometer say the vehicle did not move so, is taken as a jump of the fix's frame (a VIO re-localisation): the jump is learnt as an offset, taken out of later fixes, and the fix fused on. 0 never (the fix is rejected and, after EKF_FIX_TOUT, the position reset to it)."
  EKF_EVP_JMP_N:
    default: 5
    min: 1
    max: 100
    unit: "-"
    type: int
    reboot_required: true
    description: "Re-anchoring of the position fix (design.md §5.3). The fixes, from the first of the jump, whose innovations must agree with one another (within the fix gate) before the jump is taken as an offset of the fix's frame; their mean is the offset. Fewer than EKF_DIV_REJECT, so that it comes before the fix's rejection counts as divergence."
  EKF_IMU_STK_N:
    default: 20
    min: 2
    max: 10000
    unit: "-"
    type: int
    description: IMU plausibility (design.md §5.3). A gyro or accelerometer giving the same 3-vector, bit for bit, this many fresh samples in a row while flying is failed (stuck); a real sensor's noise never repeats a sample.
  EKF_IMU_GJMP:
    default: 3.0
    min: 0.01
    max: 1000.0
    unit: rad/s
    description: IMU plausibility (design.md §5.3). A gyro sample-to-sample step beyond this on any axis (300 rad/s^2 at 100 Hz) counts toward garbage (EKF_IMU_JMP_N).
  EKF_IMU_AJMP:
    default: 30.0
    min: 0.1
    max: 10000.0
    unit: m/s^2
    description: IMU plausibility (design.md §5.3). An accelerometer sample-to-sample step beyond this on any axis (3000 m/s^3 at 100 Hz) counts toward garbage (EKF_IMU_JMP_N).
  EKF_IMU_JMP_N:
    default: 6
    min: 1
    max: 1000
    unit: "-"
    type: int
    description: IMU plausibility (design.md §5.3). A gyro or accelerometer is failed (garbage) when its leaky count of steps past EKF_IMU_GJMP / EKF_IMU_AJMP (+1 per step, -0.2 per plausible sample) reaches this. 6 rides out a touchdown's shock (the stiff contact gives up to 3.6 over a bounce) and finds garbage in 0.08 s (0.13 s at the 99th percentile).
  EKF_IMU_BIAS:
    default: 1
    min: 0
    max: 1
    unit: "-"
    type: int
    reboot_required: true
    values: {0: "off", 1: "a bias step of the gyro or the accelerometer is found, named and re-learnt"}
    description: IMU bias-step test (design.md §5.3.1). A gyro whose bias steps shows as the magnetometer and the fix disagreeing with the propagated state together, each with a signed mean of its normalised innovations past EKF_IMU_BIAS_R; an accelerometer as the fix disagreeing past twice that while the magnetometer agrees. The part is reported (wrong), its bias covariance reopened (EKF_IMU_BIAS_GB / EKF_IMU_BIAS_AB) and the aiding sensors' consistency held for EKF_IMU_BIAS_H, so they are not blamed.
  EKF_IMU_BIAS_T:
    default: 0.1
    min: 0.01
    max: 10.0
    unit: s
    reboot_required: true
    description: IMU bias-step test (design.md §5.3.1). Time constant of the signed mean of each aiding sensor's normalised innovations (and of their mean square).
  EKF_IMU_BIAS_R:
    default: 1.5
    min: 0.1
    max: 100.0
    unit: SD
    reboot_required: true
    description: IMU bias-step test (design.md §5.3.1). An axis of an aiding sensor disagrees when the signed mean of its normalised innovation passes this times the sensor's own measured RMS (its baseline over 2 s, at least the model's 1); a sensor's white noise, at its model or ten times it, leaves the signed mean near zero beside its RMS. The accelerometer's single witness (the fix) must pass twice this.
  EKF_IMU_BIAS_P:
    default: 0.06
    min: 0.0
    max: 10.0
    unit: s
    reboot_required: true
    description: IMU bias-step test (design.md §5.3.1). How long the gyro's or the accelerometer's condition must hold before the part is reported wrong.
  EKF_IMU_BIAS_H:
    default: 3.0
    min: 0.0
    max: 60.0
    unit: s
    reboot_required: true
    description: IMU bias-step test (design.md §5.3.1). After a detection the fix's rejection count and the magnetometer's and barometer's consistency are held this long while the bias is re-learnt (the step's innovations are not theirs).
  EKF_IMU_BIAS_GB:
    default: 0.05
    min: 1.0e-6
    max: 1.0
    unit: rad/s
    reboot_required: true
    description: IMU bias-step test (design.md §5.3.1). The gyro bias 1 sigma its covariance is reopened to on a detected step (EKF_P0_GBIAS is the turn-on range; a step past the test is larger); the attitude covariance grows by what such a step integrates since the evidence began.
  EKF_IMU_BIAS_AB:
    default: 0.3
    min: 1.0e-6
    max: 10.0
    unit: m/s^2
    reboot_required: true
    description: IMU bias-step test (design.md §5.3.1). The accelerometer bias 1 sigma its covariance is reopened to on a detected step (EKF_P0_ABIAS, 0.05, re-learns a 0.5 m/s^2 step too slowly - the fix is lost); the velocity covariance grows by what such a step integrates since the evidence began and the position is reset to the fix.

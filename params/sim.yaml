# Simulation settings for the sitl plant (design.md §3.4-§3.6, §6.1). Each entry: value, unit, description.
# Loaded by sitl.config.SimConfig.from_yaml; unknown keys are an error.
physics:
  rate_hz:        {value: 1000,   unit: Hz,  description: "fixed-step physics rate (RK4), >= 1 kHz"}
  integrator:     {value: rk4,    unit: "-", description: "rk4 (reference) or a cheaper scheme shown to match it"}
ground:
  enabled:        {value: true,   unit: bool, description: "ground contact at z = 0 (world z up)"}
  stiffness:      {value: 4.0e+5, unit: N/m,  description: "contact spring (per vehicle, split among the feet), used only while penetrating; 0.12 mm static sink, ~4 mm on a 0.5 m drop"}
  damping:        {value: 2800.0, unit: N*s/m, description: "contact damper (per vehicle, split among the feet); ~critical (zeta 0.99) for heave"}
  friction:       {value: 0.8,    unit: "-",  description: "Coulomb friction coefficient (horizontal)"}
  friction_speed: {value: 0.02,   unit: m/s,  description: "slip speed below which friction is viscous (regularised Coulomb)"}
  gear_x:         {value: 0.15,   unit: m,    description: "landing feet at body x = +-gear_x"}
  gear_y:         {value: 0.15,   unit: m,    description: "landing feet at body y = +-gear_y"}
  gear_height:    {value: 0.0,    unit: m,    description: "landing feet below the CoM along body z (0: the CoM rests at z = 0)"}
initial:
  height:         {value: 0.0,    unit: m,   description: "initial height above ground (0 = resting on the ground)"}
link:
  imu_rate_hz:    {value: 100,    unit: Hz,  description: "HIL_SENSOR rate = lockstep step rate"}
  heartbeat_hz:   {value: 1.0,    unit: Hz,  description: "plant HEARTBEAT rate while waiting for the autopilot"}
  truth_rate_hz:  {value: 100,    unit: Hz,  description: "HIL_STATE_QUATERNION rate (ground truth, scoring only)"}
  resend_timeout_s: {value: 0.5,  unit: s,   description: "wall time without the step's HIL_ACTUATOR_CONTROLS before the same HIL_SENSOR is re-sent"}
  autopilot_timeout_s: {value: 10.0, unit: s,  description: "wall time of autopilot silence after which the plant waits for a new HEARTBEAT (then --on-reconnect); generous: a loaded 2-core machine can stall a process for seconds"}
sensors:
  noiseless:      {value: false,  unit: bool, description: "turn every noise, bias and latency off"}
  gyro_noise:     {value: 0.003,  unit: rad/s, description: "gyro white noise per sample (1 sigma)"}
  gyro_bias0:     {value: 0.01,   unit: rad/s, description: "gyro turn-on bias, uniform in +-value per axis"}
  gyro_bias_rw:   {value: 1.0e-4, unit: rad/s/sqrt(s), description: "gyro bias random walk"}
  accel_noise:    {value: 0.03,   unit: m/s^2, description: "accelerometer white noise per sample (1 sigma)"}
  accel_bias0:    {value: 0.05,   unit: m/s^2, description: "accelerometer turn-on bias, uniform in +-value per axis"}
  accel_bias_rw:  {value: 1.0e-3, unit: m/s^2/sqrt(s), description: "accelerometer bias random walk"}
  mag_rate_hz:    {value: 100,    unit: Hz,  description: "magnetometer rate"}
  mag_noise:      {value: 0.003,  unit: gauss, description: "magnetometer white noise per sample"}
  mag_field_ned:  {value: [0.21, 0.0, 0.43], unit: gauss, description: "earth field in NED"}
  baro_rate_hz:   {value: 50,     unit: Hz,  description: "barometer rate"}
  baro_noise:     {value: 0.1,    unit: m,   description: "barometer noise, metres equivalent"}
  baro_drift_rw:  {value: 0.002,  unit: m/sqrt(s), description: "barometer slow drift (random walk)"}
  fix_rate_hz:    {value: 50,     unit: Hz,  description: "position fix (motion capture / vision) rate"}
  fix_noise:      {value: 0.01,   unit: m,   description: "position fix noise per axis (1 sigma)"}
  fix_latency:    {value: 0.010,  unit: s,   description: "position fix latency (usec stamps measurement time)"}
  gps_enabled:    {value: false,  unit: bool, description: "send HIL_GPS"}
  gps_rate_hz:    {value: 10,     unit: Hz,  description: "GPS rate"}
  gps_noise:      {value: 0.5,    unit: m,   description: "GPS horizontal noise (1 sigma)"}
  gps_noise_v:    {value: 1.0,    unit: m,   description: "GPS vertical noise (1 sigma)"}
  gps_vel_noise:  {value: 0.1,    unit: m/s, description: "GPS velocity noise per axis (1 sigma)"}
home:
  lat_deg:        {value: 51.0784, unit: deg, description: "home latitude (Calgary, the paper's university)"}
  lon_deg:        {value: -114.1340, unit: deg, description: "home longitude"}
  alt_m:          {value: 1111.0, unit: m,   description: "home altitude AMSL"}
wind:
  model:          {value: none,   unit: "-", description: "none | paper | paper-physical | dryden | gust"}
  V0:             {value: 5.0,    unit: m/s, description: "reference wind speed at h0 (paper Fig. 9 peak)"}
  h0:             {value: 5.0,    unit: m,   description: "reference height of the power-law profile (the hover height of the paper path)"}
  P:              {value: 0.143,  unit: "-", description: "power-law exponent (1/7, open terrain)"}
  h_min:          {value: 0.1,    unit: m,   description: "height clamp of the wind profiles (design.md §3.5: h >= 0.1 m)"}
  gust_min_ratio: {value: 0.42,   unit: "-", description: "lower bound of the seeded gust envelope (2.1/5)"}
  gust_interval:  {value: 10.0,   unit: s,   description: "paper envelope cycle: a seeded dip, then a gradual recovery to 1"}
  gust_fall_time: {value: 1.0,    unit: s,   description: "paper envelope: time to fall to the cycle's seeded depth (< gust_interval)"}
  azimuth0:       {value: 0.0,    unit: rad, description: "initial wind azimuth (direction blown toward, from W x toward W y)"}
  azimuth_interval: {value: 5.0,  unit: s,   description: "interval between random azimuth steps"}
  A:              {value: 0.613,  unit: N*s^2/m^4, description: "wind pressure factor 9.81/16 (= rho/2)"}
  delta1:         {value: 0.1,    unit: "-", description: "lateral shape factor"}
  delta2:         {value: 0.2,    unit: "-", description: "frontal shape factor"}
  delta3:         {value: 0.1,    unit: "-", description: "top-face fill factor, S_top = delta3 h2 h3 (not in the paper; physical models only)"}
  h1:             {value: 0.3,    unit: m,   description: "cube dimension h1"}
  h2:             {value: 1.2,    unit: m,   description: "cube dimension h2"}
  h3:             {value: 0.8,    unit: m,   description: "cube dimension h3"}
  dryden_sigma:   {value: null,   unit: m/s, description: "Dryden sigma for all three axes; null = MIL-HDBK-1797 low-altitude intensities from dryden_mean"}
  dryden_mean:    {value: 3.0,    unit: m/s, description: "mean wind W20 at 20 ft (6.096 m) for dryden and gust (sets intensities and time scales)"}
  mean_azimuth:   {value: 0.0,    unit: rad, description: "direction of the dryden/gust mean wind (blown toward, from W x toward W y)"}
  dryden_min_airspeed: {value: 1.0, unit: m/s, description: "floor of the airspeed that turns Dryden scale lengths into time constants"}
  gust_amplitude: {value: 3.0,    unit: m/s, description: "discrete 1-cos gust peak speed"}
  gust_duration:  {value: 2.0,    unit: s,   description: "discrete gust length (up and back down)"}
  gust_start:     {value: 5.0,    unit: s,   description: "time of the first discrete gust"}
  gust_period:    {value: 20.0,   unit: s,   description: "repeat period of the discrete gusts (0 = a single gust)"}
  gust_azimuth:   {value: 1.5708, unit: rad, description: "direction of the discrete gust (pi/2: toward W +y, west)"}
plant:
  changes:        {value: [],     unit: "-", description: "plant-only perturbations of the airframe, applied before any --plant (design.md §3.7): a list of NAME=VALUE or NAME=xFACTOR, e.g. [mass=x1.2, motor_tau=0.06, C_T=x0.9]; the autopilot's model is never changed"}

# Simulation settings for the sitl plant (DESIGN §3.4-§3.6, §6.1). Each entry: value, unit, description.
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
home:
  lat_deg:        {value: 51.0784, unit: deg, description: "home latitude (Calgary, the paper's university)"}
  lon_deg:        {value: -114.1340, unit: deg, description: "home longitude"}
  alt_m:          {value: 1111.0, unit: m,   description: "home altitude AMSL"}
wind:
  model:          {value: none,   unit: "-", description: "none | paper | paper-physical | dryden"}
  V0:             {value: 5.0,    unit: m/s, description: "reference wind speed at h0 (paper Fig. 9 peak)"}
  h0:             {value: 5.0,    unit: m,   description: "reference height of the power-law profile"}
  P:              {value: 0.143,  unit: "-", description: "power-law exponent (1/7, open terrain)"}
  gust_min_ratio: {value: 0.42,   unit: "-", description: "lower bound of the seeded gust envelope (2.1/5)"}
  azimuth_interval: {value: 5.0,  unit: s,   description: "interval between random azimuth steps"}
  A:              {value: 0.613,  unit: N*s^2/m^4, description: "wind pressure factor 9.81/16 (= rho/2)"}
  delta1:         {value: 0.1,    unit: "-", description: "lateral shape factor"}
  delta2:         {value: 0.2,    unit: "-", description: "frontal shape factor"}
  h1:             {value: 0.3,    unit: m,   description: "cube dimension h1"}
  h2:             {value: 1.2,    unit: m,   description: "cube dimension h2"}
  h3:             {value: 0.8,    unit: m,   description: "cube dimension h3"}
  dryden_sigma:   {value: 1.0,    unit: m/s, description: "Dryden turbulence intensity (1 sigma, each axis)"}
  dryden_mean:    {value: 3.0,    unit: m/s, description: "Dryden mean wind speed at 6 m (sets the scale lengths)"}

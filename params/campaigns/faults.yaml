# Monte Carlo over injected failures (design.md §3.9, §5.3, §5.4, §7.4):
#   navig8 campaign params/campaigns/faults.yaml --runs 200 --out out/campaign-faults
# One failure per run, its unit x type drawn uniformly from the list and its start uniformly over
# the path; paper path in paper wind, EKF feedback, the plant otherwise nominal. The report counts
# the outcomes by kind (ok, failsafe:<kind>, diverged); each flight's summary lists the failure
# as injected and as detected (faults: detected_t_s, action) and its touchdown, if any.
seed: 2027
case: paper
duration: 150
feedback: ekf
params: null
mode: joint
seeds: [1, 1000000]
wind: {paper: 1.0}
faults:
  specs: [motor:1=stuck, motor:2=stuck, motor:3=stuck, motor:2=off, servo:1=stuck, servo:3=stuck,
          blade:1=stuck, blade:2=stuck, gyro=off, accel=garbage, mag=off, mag=garbage, mag=stuck,
          mag=intermittent, baro=off, baro=garbage, vio=off, vio=garbage, vio=intermittent,
          motor:1=wrong, motor:2=slow, motor:3=delayed, servo:1=wrong, blade:1=wrong, gyro=slow,
          mag=wrong, baro=wrong, vio=delayed, vio=slow]
  time: {uniform: [10.0, 140.0]}
nominal: {seeds: [1, 2, 3, 4, 5], wind: paper}
within: 2.0
worst: 5

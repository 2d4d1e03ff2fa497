# Monte Carlo over the robustness grid of bench/margins.py (design.md §7.1, §7.4):
#   navig8 campaign params/campaigns/margins.yaml --runs 200 --out out/campaign-margins
# One plant or sensor change per run (one-at-a-time), sampled over a range that spans each row's
# boundary, paper path in paper wind (Dryden for the turbulence row), EKF feedback; the report's
# "margins" give, per row, the sampled range within 2x the nominal RMSE (every axis; nominal =
# mean of seeds 1-5), the first value outside and the first failure: the margins table again,
# from random samples instead of a grid.
seed: 2026
case: paper
duration: 150
feedback: ekf
params: null
mode: one-at-a-time
seeds: [1, 1000000]
wind: {paper: 1.0}
plant:
  C_T:        {factor: {uniform: [0.4, 2.6]}}
  mass:       {factor: {uniform: [0.8, 2.3]}}
  inertia:    {factor: {loguniform: [0.3, 3.6]}}
  motor_tau:  {factor: {uniform: [1.0, 4.0]}}
  servo_tau:  {factor: {uniform: [1.0, 4.5]}}
sim:
  "sensors.gyro_noise,sensors.accel_noise": {factor: {uniform: [1.0, 3.5]}}
  sensors.fix_latency: {value: {uniform: [0.0, 0.15]}}
  wind.dryden_mean: {value: {uniform: [1.0, 25.0]}, wind: dryden}
nominal: {seeds: [1, 2, 3, 4, 5], wind: paper}
within: 2.0
worst: 5

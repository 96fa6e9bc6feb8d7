#!/bin/bash
# The Franka path's fault suite on franky-sim (docs/real_robot.md, "The fault suite on franky-sim").
# Each file: cfpred experiment franka-faults --from FILE prints its table.
export OMP_NUM_THREADS=1 CFPRED_THREADS=1 MUJOCO_GL=egl
# 2026-12-22, the code of 7ac7fea (before the Net Exception fix), one core beside the horizon ablation:
taskset -c 1 cfpred experiment franka-faults --trials 24 --seed 0 --json results/faults/franka_seed_0_trials_24_before_net_exception_fix.json
# 2026-12-22, the code of 530f1d0 (the fix), one core:
taskset -c 1 cfpred experiment franka-faults --trials 8 --seed 1 --json results/faults/franka_seed_1_trials_8.json
# 2026-12-23, the code of 3c21552, one core beside a learning benchmark on the other (37.6 min):
taskset -c 1 cfpred experiment franka-faults --work runs/faults26/work --trials 24 --seed 0 --json results/faults/franka_seed_0_trials_24.json

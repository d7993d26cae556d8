#!/usr/bin/env bash
# The MuJoCo reproduction (InvertedPendulum-v5, Hopper-v5: the tasks Colab runs), full protocol, in the
# order that leaves an interrupted grid most useful: first what the lessons show. Rerun it to resume:
# finished runs are skipped and an interrupted one continues from its checkpoint. Then
# `python -m ddpg_lib report` rebuilds every table from the run files.
set -euo pipefail
cd "$(dirname "$0")/.."
run() { python -m ddpg_lib reproduce "$@" --no-progress; }

run table1 --simulator mujoco                                   # Table 1 + Figure 2: 12 runs
run lap --simulator mujoco                                      # LAP and PAL, both tasks: 12 more
run td3repo_onebyone_ddpg                                       # PyBullet, 40k steps: which preset detail costs DDPG (lesson 02)
run table1 --simulator mujoco --env-id Hopper-v5 --seeds 3-9    # the Hopper ten seeds: 14 more
run td3repo --simulator mujoco                                  # the td3-repo preset: 12
run alpha0 --simulator mujoco                                   # the alpha = 0 control: 3
run figure1 --simulator mujoco                                  # the beta schedules: 9 more
# The bias-decay cell of the td3-repo one-at-a-time grid (DDPG + PER, 40k steps): 3 more, for the
# cross-simulator table's row "Decaying the critic's biases lets DDPG + PER leave the trap" (finished runs are kept).
for seed in 0 1 2; do
  python -m ddpg_lib train --env-id InvertedPendulum-v5 --algo ddpg_per --critic-decay-biases true \
    --total-steps 40000 --seed "$seed" --out results --resume --no-progress
done
# Beyond the report (its future work, lesson 07): two more locomotion tasks, then n-step returns: 24 more.
run locomotion_mujoco                                           # DDPG, DDPG + PER on HalfCheetah-v5, Walker2d-v5: 12
run nstep_mujoco                                                # n = 3 against n = 1 (Table 1's runs): 12

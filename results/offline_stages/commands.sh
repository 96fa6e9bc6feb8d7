#!/bin/bash
# Since the paper profile's offline mix hands over inside its budget (results/handover_budget), its
# earlier PBVS-and-random mix, which these runs used (and `cfpred collect` still collects by default), is
# `experiment learning --profile paper --handover-fraction 0 --handover-within-budget`.
# Issue 27 item 4: the paper profile's online stage (50k steps, synchronous, one core each) on offline stages
# 0-4 (pipeline seeds, each its own dataset and GVF), policy seeds 0, 1, 2. Stage 0's runs are
# results/horizons/all (the horizon ablation's `all` arm: the same configuration; offline_0 links there).
# Ran 2026-12-22 with stages 1-3 on core 1 and stage 4 on core 0, from a snapshot of the code at d57d7bd
# plus the --offline-seeds option; the table: cfpred experiment stages-table results/offline_stages
export OMP_NUM_THREADS=1 CFPRED_THREADS=1 MUJOCO_GL=egl
taskset -c 1 cfpred experiment learning --profile paper --steps 50000 --offline-seeds 1,2,3 --seeds 0,1 --out runs/offline_stages/paper_50k
taskset -c 0 cfpred experiment learning --profile paper --steps 50000 --offline-seeds 4, --seeds 0,1 --out runs/offline_stages/paper_50k_s4
taskset -c 1 cfpred experiment learning --profile paper --steps 50000 --offline-seeds 1,2,3 --seeds 2, --out runs/offline_stages/paper_50k
taskset -c 1 cfpred experiment learning --profile paper --steps 50000 --offline-seeds 4, --seeds 2, --out runs/offline_stages/paper_50k_s4
# Stage 0's GVF config (its resampling figures), from the same stage rebuilt as Fig. 4's runs/fig4/offline:
taskset -c 0 cfpred collect --out runs/fig4/offline/dataset --transitions-per-controller 20000 --seed 0
taskset -c 0 cfpred train-gvf --dataset runs/fig4/offline/dataset --out runs/fig4/offline/gvf --steps 10000 --seed 0 --checkpoint-interval 1000
# Archived: each run's config.json, episodes.csv, eval.csv, summary.json and each stage's GVF config.json
for root in runs/offline_stages/paper_50k runs/offline_stages/paper_50k_s4; do
  for stage in "$root"/offline_*; do
    name=$(basename "$stage"); mkdir -p "results/offline_stages/$name"
    cp "$stage/gvf/config.json" "results/offline_stages/$name/gvf_config.json"
    for run in "$stage"/seed_*; do
      [ -f "$run/policy/summary.json" ] || continue
      mkdir -p "results/offline_stages/$name/$(basename "$run")"
      cp "$run"/policy/{config.json,episodes.csv,eval.csv,summary.json} "results/offline_stages/$name/$(basename "$run")/"
    done
  done
done
ln -sfn ../horizons/all results/offline_stages/offline_0
cp runs/fig4/offline/gvf/config.json results/horizons/all/gvf_config.json

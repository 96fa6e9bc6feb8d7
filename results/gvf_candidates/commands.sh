#!/bin/bash
# Since the paper profile's offline mix hands over inside its budget (results/handover_budget), its
# earlier PBVS-and-random mix, which these runs used (and `cfpred collect` still collects by default), is
# `experiment learning --profile paper --handover-fraction 0 --handover-within-budget`.
# Issue 27 items 1-2: candidates beside Algorithm 1's GVF training on three fresh paper-profile datasets
# (seeds 5, 6, 7: 20k PBVS + 20k random transitions each), every arm 10k steps with the dataset's seed,
# scored on the dataset's held-out states and on the states of two online policies (early: 5k steps;
# late: 30k steps; the paper profile's online stage on that dataset's Algorithm 1 GVF, policy seed 0).
# Ran 2026-12-23 on the 2-core machine, two workers each pinned to a core, from a snapshot of the code
# (seeds 6 and 7's rec arm trained last, then each of their three score files made again with all four arms:
# the same states and targets, so the other arms' figures are unchanged).
# Tables: cfpred experiment gvf-seeds results/gvf_candidates [--states early|late] [--components 0.9]
export OMP_NUM_THREADS=1 CFPRED_THREADS=1 MUJOCO_GL=egl
for s in 5 6 7; do
  d=runs/p27/seed_$s
  cfpred collect --out $d/dataset --transitions-per-controller 20000 --seed $s
  cfpred train-gvf --dataset $d/dataset --out $d/gvf_ir --seed $s                        # Algorithm 1
  cfpred train-gvf --dataset $d/dataset --out $d/gvf_ln --seed $s --layer-norm           # LayerNorm in the head
  cfpred train-gvf --dataset $d/dataset --out $d/gvf_clip --seed $s --rho-clip 1         # rho truncated at 1
  cfpred train-gvf --dataset $d/dataset --out $d/gvf_rec --seed $s --behaviour recorded  # the controllers' own mu
  models="--model $d/gvf_ir --compare $d/gvf_ln --compare $d/gvf_clip --compare $d/gvf_rec"
  cfpred eval-gvf $models --dataset $d/dataset --json | tail -1 > results/gvf_candidates/seed_$s/heldout.json
  for stage in early:5000 late:30000; do
    name=${stage%:*}; out=runs/p27/$name
    mkdir -p $out/offline_$s && ln -sfn ../../seed_$s/dataset $out/offline_$s/dataset && ln -sfn ../../seed_$s/gvf_ir $out/offline_$s/gvf
    cfpred experiment learning --profile paper --out $out --offline-seeds $s, --seeds 0, --steps ${stage#*:}
    cfpred eval-gvf $models --on-policy $out/offline_$s/seed_0/policy --json | tail -1 > results/gvf_candidates/seed_$s/$name.json
    mkdir -p results/gvf_candidates/seed_$s/policy_$name
    cp $out/offline_$s/seed_0/policy/{config.json,episodes.csv,eval.csv,summary.json} results/gvf_candidates/seed_$s/policy_$name/
  done
  for arm in ir ln clip rec; do cp $d/gvf_$arm/config.json results/gvf_candidates/seed_$s/gvf_${arm}_config.json; done
done
# Seed 8 (2026-12-23, the same machine, from a snapshot of 46c9016): the ir and clip arms only, for the online
# comparison of results/rho_clip_online (its commands.sh has the collection and training lines):
d=runs/p27/seed_8
cfpred eval-gvf --model $d/gvf_ir --compare $d/gvf_clip --dataset $d/dataset --json | tail -1 > results/gvf_candidates/seed_8/heldout.json
for arm in ir clip; do cp $d/gvf_$arm/config.json results/gvf_candidates/seed_8/gvf_${arm}_config.json; done

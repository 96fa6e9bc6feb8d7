#!/bin/bash
# Issue 27: the handover mix inside the paper's budget. Each paper-profile offline stage S (5-8) collected
# again with a quarter of its episodes PBVS handing over to the random controller at a step drawn from
# 10-40 (`collect --transitions-per-controller 20000 --handover-fraction 0.25`: still exactly 20k actions
# chosen by PBVS and 20k by the random controller), its Algorithm 1 GVF (train-gvf --seed S, 10k steps),
# scored beside stage S's ir and clip GVFs (results/gvf_candidates, results/rho_clip_online) on the same
# states, and the paper profile's online stage on it (30k steps, policy seeds 0-2, synchronous on one core),
# against results/rho_clip_online/ir (the same stages' and seeds' runs on the paper's PBVS and random runs).
# `--handover-fraction 0.25 --handover-within-budget` is what the paper profile now does by itself.
# Ran 2026-12-23 on the 2-core machine, two workers each pinned to a core (stages 5, 7 and 6, 8; the score
# files beside them as a third process), from snapshots of the code at 4304955 (collection, GVFs, online
# runs) and 0957c97 (the test collections and every score file).
# Tables: cfpred experiment stages-table results/rho_clip_online/ir --against results/handover_budget/hand
#         cfpred experiment stages-table results/handover_budget/hand
#         cfpred experiment gvf-seeds results/handover_budget --states test_set_paper   (also test_set, early, late, late_hand)
export OMP_NUM_THREADS=1 CFPRED_THREADS=1 MUJOCO_GL=egl
# Two test collections no GVF trained on (reset seeds 1000-1063 and 2000-2062; the training stages' are 5-508):
cfpred collect --out runs/p27/test_set --transitions-per-controller 2500 --handover-fraction 0.25 --seed 1000
cfpred collect --out runs/p27/test_set_paper --transitions-per-controller 2500 --seed 2000
for s in 5 6 7 8; do
  d=runs/p27/seed_$s
  cfpred collect --out $d/dataset_hand --transitions-per-controller 20000 --handover-fraction 0.25 --seed $s
  cfpred train-gvf --dataset $d/dataset_hand --out $d/gvf_hand --seed $s
  root=runs/p27/late_hand; mkdir -p $root/offline_$s
  ln -sfn ../../seed_$s/dataset_hand $root/offline_$s/dataset
  ln -sfn ../../seed_$s/gvf_hand $root/offline_$s/gvf
  for p in 0 1 2; do
    cfpred experiment learning --profile paper --handover-fraction 0.25 --handover-within-budget --out $root --offline-seeds $s, --seeds $p, --steps 30000
  done
  models="--model $d/gvf_ir --compare $d/gvf_clip --compare $d/gvf_hand"
  out=results/handover_budget/seed_$s; mkdir -p $out
  for t in test_set test_set_paper; do cfpred eval-gvf $models --test-dataset runs/p27/$t --json | tail -1 > $out/$t.json; done
  # The states of stage S's ir policies at 5k and 30k steps (results/gvf_candidates, rho_clip_online; early: 5-7),
  # and of its hand policy (seed 0, 30k steps):
  for p in early:runs/p27/early late:runs/p27/late late_hand:runs/p27/late_hand; do
    run=${p#*:}/offline_$s/seed_0/policy
    [ -d $run ] && cfpred eval-gvf $models --on-policy $run --json | tail -1 > $out/${p%%:*}.json
  done
  for arm in ir clip hand; do cp $d/gvf_$arm/config.json $out/gvf_${arm}_config.json; done
done
# Archived: each hand GVF's config.json, each run's config.json, episodes.csv, eval.csv and summary.json
for s in 5 6 7 8; do
  hand=results/handover_budget/hand/offline_$s; mkdir -p $hand
  cp runs/p27/seed_$s/gvf_hand/config.json $hand/gvf_config.json
  for p in 0 1 2; do
    run=runs/p27/late_hand/offline_$s/seed_$p/policy
    [ -f $run/summary.json ] || continue
    mkdir -p $hand/seed_$p && cp $run/{config.json,episodes.csv,eval.csv,summary.json} $hand/seed_$p/
  done
done
# Stage 9, the fifth offline stage (2026-12-23, the hand arm only: its paper-mix GVFs were not trained), from a
# snapshot of bc13d0f, whose paper profile hands over by itself; seeds 0 and 1/2 on the two cores:
d=runs/p27/seed_9
cfpred collect --out $d/dataset_hand --transitions-per-controller 20000 --handover-fraction 0.25 --seed 9
cfpred train-gvf --dataset $d/dataset_hand --out $d/gvf_hand --seed 9
mkdir -p runs/p27/late_hand/offline_9
ln -sfn ../../seed_9/dataset_hand runs/p27/late_hand/offline_9/dataset
ln -sfn ../../seed_9/gvf_hand runs/p27/late_hand/offline_9/gvf
for p in 0 1 2; do
  cfpred experiment learning --profile paper --out runs/p27/late_hand --offline-seeds 9, --seeds $p, --steps 30000
done
hand=results/handover_budget/hand/offline_9; mkdir -p $hand; cp $d/gvf_hand/config.json $hand/gvf_config.json
for p in 0 1 2; do
  mkdir -p $hand/seed_$p && cp runs/p27/late_hand/offline_9/seed_$p/policy/{config.json,episodes.csv,eval.csv,summary.json} $hand/seed_$p/
done

#!/bin/bash
# Since the paper profile's offline mix hands over inside its budget (results/handover_budget), its
# earlier PBVS-and-random mix, which these runs used (and `cfpred collect` still collects by default), is
# `experiment learning --profile paper --handover-fraction 0 --handover-within-budget`.
# Issue 27: does the rho truncation (train-gvf --rho-clip 1, the only candidate with a consistent gain in
# results/gvf_candidates) buy online steps? The paper profile's online stage (CrossQ on [psi, F] with the
# auxiliary reward and the prior data, 30k steps, synchronous on one core each) on the Algorithm 1 GVF (ir)
# and on the truncated one (clip) of the same dataset, policy seeds 0, 1, 2, on offline stages 5-8 (each
# `collect --transitions-per-controller 20000 --seed S` and its GVFs `train-gvf --seed S`, 10k steps).
# Stages 5-7's datasets and GVFs are results/gvf_candidates' (their ir arm's seed-0 runs are its late
# policies, copied here); stage 8 new. Ran 2026-12-23 on the 2-core machine, two workers each pinned to
# a core, from a snapshot of the code at 46c9016.
# Tables: cfpred experiment stages-table results/rho_clip_online/ir --against results/rho_clip_online/clip
#         cfpred experiment stages-table results/rho_clip_online/clip          (and .../ir)
#         cfpred experiment gvf-seeds results/gvf_candidates --online results/rho_clip_online/ir --online results/rho_clip_online/clip
export OMP_NUM_THREADS=1 CFPRED_THREADS=1 MUJOCO_GL=egl
for s in 8; do
  d=runs/p27/seed_$s
  cfpred collect --out $d/dataset --transitions-per-controller 20000 --seed $s
  cfpred train-gvf --dataset $d/dataset --out $d/gvf_ir --seed $s
  cfpred train-gvf --dataset $d/dataset --out $d/gvf_clip --seed $s --rho-clip 1
  cfpred eval-gvf --model $d/gvf_ir --compare $d/gvf_clip --dataset $d/dataset --json | tail -1 > results/gvf_candidates/seed_$s/heldout.json
done
for s in 5 6 7 8; do
  for arm in ir clip; do
    root=runs/p27/late; [ $arm = clip ] && root=runs/p27/late_clip
    mkdir -p $root/offline_$s
    ln -sfn ../../seed_$s/dataset $root/offline_$s/dataset
    ln -sfn ../../seed_$s/gvf_$arm $root/offline_$s/gvf
    for p in 0 1 2; do
      cfpred experiment learning --profile paper --out $root --offline-seeds $s, --seeds $p, --steps 30000
    done
  done
done
# Archived: each run's config.json, episodes.csv, eval.csv, summary.json and each stage's GVF config.json
for arm in ir clip; do
  root=runs/p27/late; [ $arm = clip ] && root=runs/p27/late_clip
  for s in 5 6 7 8; do
    out=results/rho_clip_online/$arm/offline_$s; mkdir -p $out
    cp runs/p27/seed_$s/gvf_$arm/config.json $out/gvf_config.json
    for p in 0 1 2; do
      [ -f $root/offline_$s/seed_$p/policy/summary.json ] || continue
      mkdir -p $out/seed_$p && cp $root/offline_$s/seed_$p/policy/{config.json,episodes.csv,eval.csv,summary.json} $out/seed_$p/
    done
  done
  for s in 8; do cp runs/p27/seed_$s/gvf_$arm/config.json results/gvf_candidates/seed_$s/gvf_${arm}_config.json; done
done

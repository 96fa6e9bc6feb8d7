#!/bin/bash
# Issue 28: Fig. 4 with an offline stage per seed. Seed S of every arm learns on pipeline seed S's own
# offline stage (the paper profile's dataset, GVF and, for the arms that read one, representation models,
# built once in OUT/offline_S and shared by that seed's arms), so that the intervals hold the offline
# stage's variance; the committed results/fig4 (every seed on one stage) stay as they are.
# Each seed's panels run one after another on one core (two seeds side by side on the 2-core machine),
# synchronous, one torch and one XLA thread, from a snapshot of the code (2026-12-24: for panels B and D the
# code of e6ccf87, taken before its panel-A arm, report and lint edits; panels B and D of seeds 0 and 1 first).
# Table, verdicts, plots and compute per panel: cfpred experiment fig4-report --panel all --results results/fig4_stages
# A seed's arms must share its GVF: fig4-report refuses a panel whose arms of one seed carry different
# gvf_model_hash values. A stage rebuilt on a fresh machine of this kind gave the same GVF hash (stage 0,
# 2026-12-24: b3fc61b30a262817), so a seed's arms may span sessions; on another kind of machine, check the hash.
export OMP_NUM_THREADS=1 CFPRED_THREADS=1 MUJOCO_GL=egl
chain() {  # chain CORE SEED PANELS...: one seed's panels on one core
  local core=$1 seed=$2; shift 2
  for panel in "$@"; do
    taskset -c "$core" cfpred experiment fig4 --panel "$panel" --seeds "$seed", --offline-per-seed \
      --out runs/f28/core"$core" --results results/fig4_stages --num-cpus 1
  done
}
# Each stage's GVF scored as the paper pipeline scores it (its held-out states; offline_S_gvf.txt):
for s in 0 1; do
  cfpred eval-gvf --model runs/f28/core$s/offline_$s/gvf --dataset runs/f28/core$s/offline_$s/dataset \
    --states 100 --rollouts 16 --horizon 100 --seed $s --json > results/fig4_stages/offline_${s}_gvf.txt
done
chain 0 0 B D A C B_sac &
chain 1 1 B D A C B_sac &
wait
# Seeds 2-4 the same way (chain 0 2 ..., chain 1 3 ..., then chain 0 4 ...).
# 2026-12-24, a second session on the same machine (the stages still in runs/f28): panel A's other arms on stage 0
# (chain 0 0 A, from a snapshot of the code of 7ea8d73: psi taken from panel B's oracle, classifier, pose_regression,
# end_to_end, true_pose); panel A on stage 1 begun at the session's end (its out runs/f28/core1, where stage 1 is).
# 2026-12-24, a third session on a fresh machine (nothing of runs/ left): stage 0 rebuilt (same GVF and classifier
# hashes), then panel C on it, two jobs side by side (the oracle arm is panel A's classifier run, its twin):
taskset -c 0 cfpred experiment fig4 --panel C --arms oracle,auxiliary,terminal --seeds 0, --offline-per-seed \
  --offline runs/f28/core0 --out runs/f28/core0 --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel C --arms vice,auxiliary_literal --seeds 0, --offline-per-seed \
  --offline runs/f28/core0 --out runs/f28/core0c --results results/fig4_stages --num-cpus 1 &
wait
# and panel B_sac's auxiliary and oracle arms on stage 0 the same way (--panel B_sac --arms auxiliary / oracle).
taskset -c 0 cfpred experiment fig4 --panel B_sac --arms auxiliary --seeds 0, --offline-per-seed \
  --offline runs/f28/core0 --out runs/f28/core0 --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel B_sac --arms oracle --seeds 0, --offline-per-seed \
  --offline runs/f28/core0 --out runs/f28/core0c --results results/fig4_stages --num-cpus 1 &
wait
# 2026-12-25, a fourth session on the same machine as the third (stage 0 still in runs/f28/core0): panel B_sac's other
# arms on stage 0, and stage 1 built again in runs/f28/core1 (GVF hash 6317a78547de92c5, as in 2026-12-24's) with
# panel A's classifier, pose_regression and true_pose arms on it (end_to_end left for a session with 70 minutes of a core):
taskset -c 0 cfpred experiment fig4 --panel B_sac --arms vice,terminal,auxiliary_literal --seeds 0, --offline-per-seed \
  --offline runs/f28/core0 --out runs/f28/core0 --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel A --arms classifier,pose_regression,true_pose --seeds 1, --offline-per-seed \
  --out runs/f28/core1 --results results/fig4_stages --num-cpus 1 &
wait
# and then panel B_sac on stage 1 (stage 1's out runs/f28/core1, a second job's runs/f28/core1c), two arms at a time:
taskset -c 0 cfpred experiment fig4 --panel B_sac --arms auxiliary,vice --seeds 1, --offline-per-seed \
  --offline runs/f28/core1 --out runs/f28/core1 --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel B_sac --arms oracle,terminal --seeds 1, --offline-per-seed \
  --offline runs/f28/core1 --out runs/f28/core1c --results results/fig4_stages --num-cpus 1 &
wait
taskset -c 0 cfpred experiment fig4 --panel B_sac --arms auxiliary_literal --seeds 1, --offline-per-seed \
  --offline runs/f28/core1 --out runs/f28/core1 --results results/fig4_stages --num-cpus 1
# and panel C on stage 1, its oracle arm panel A's classifier run (a twin), auxiliary and vice side by side:
taskset -c 0 cfpred experiment fig4 --panel C --arms oracle,auxiliary --seeds 1, --offline-per-seed \
  --offline runs/f28/core1 --out runs/f28/core1 --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel C --arms vice --seeds 1, --offline-per-seed \
  --offline runs/f28/core1 --out runs/f28/core1c --results results/fig4_stages --num-cpus 1 &
wait
# 2026-12-25, a fifth session on the same machine (stages 0 and 1 still in runs/f28): stage 2 built in runs/f28/core2
# and panel B's claim arms on it, one after another on core 1, from a snapshot of the code of d5625b0:
taskset -c 1 cfpred experiment fig4 --panel B --arms auxiliary,oracle,vice,terminal --seeds 2, --offline-per-seed \
  --out runs/f28/core2 --results results/fig4_stages --num-cpus 1
# and stage 2's GVF scored as stages 0 and 1 were (offline_2_gvf.txt):
cfpred eval-gvf --model runs/f28/core2/offline_2/gvf --dataset runs/f28/core2/offline_2/dataset \
  --states 100 --rollouts 16 --horizon 100 --seed 2 --json > results/fig4_stages/offline_2_gvf.txt
# and panel B's auxiliary_literal arm on stage 2:
taskset -c 1 cfpred experiment fig4 --panel B --arms auxiliary_literal --seeds 2, --offline-per-seed \
  --out runs/f28/core2 --results results/fig4_stages --num-cpus 1
# (stopped at 40k steps by an interrupt and resumed by the same command), then panel D on stage 2 (its force arms
# panel B's, taken as twins), its no-force arms side by side:
taskset -c 0 cfpred experiment fig4 --panel D --seeds 2, --offline-per-seed --offline runs/f28/core2 \
  --out runs/f28/core2c --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel D --arms auxiliary_no_force --seeds 2, --offline-per-seed \
  --offline runs/f28/core2 --out runs/f28/core2d --results results/fig4_stages --num-cpus 1 &
wait
# 2026-12-25, a sixth session on the same machine: stages 3 and 4 built side by side (one per core) with panel B's
# claim arms on each, one after another, from a snapshot of the code of a731974; then each stage's GVF scored:
taskset -c 0 cfpred experiment fig4 --panel B --arms auxiliary,oracle,vice,terminal --seeds 3, --offline-per-seed \
  --out runs/f28/core3 --results results/fig4_stages --num-cpus 1 &
taskset -c 1 cfpred experiment fig4 --panel B --arms auxiliary,oracle,vice,terminal --seeds 4, --offline-per-seed \
  --out runs/f28/core4 --results results/fig4_stages --num-cpus 1 &
wait
for S in 3 4; do
  cfpred eval-gvf --model runs/f28/core$S/offline_$S/gvf --dataset runs/f28/core$S/offline_$S/dataset \
    --states 100 --rollouts 16 --horizon 100 --seed $S --json > results/fig4_stages/offline_${S}_gvf.txt
done
# and then panel D on stages 3 and 4 (its force arms panel B's runs, taken as twins), side by side, from a snapshot
# of the code of 9ff8ff7:
for S in 3 4; do
  taskset -c $((S - 3)) cfpred experiment fig4 --panel D --seeds $S, --offline-per-seed --offline runs/f28/core$S \
    --out runs/f28/core${S}c --results results/fig4_stages --num-cpus 1 &
done
wait
# and panel B's auxiliary_literal on stages 3 and 4, side by side (stopped at 30k steps, resumed by the same command
# in the next session, 2026-12-25, the seventh on this machine):
for S in 3 4; do
  taskset -c $((S - 3)) cfpred experiment fig4 --panel B --arms auxiliary_literal --seeds $S, --offline-per-seed \
    --offline runs/f28/core$S --out runs/f28/core${S}c --results results/fig4_stages --num-cpus 1 &
done
wait
# and panel B_sac on stage 2 (the same session), three arms on core 0 and two on core 1, one after another, from a
# snapshot of the code of 9ff8ff7 (then panel C's terminal and auxiliary_literal arms on stage 1 on core 1):
taskset -c 0 cfpred experiment fig4 --panel B_sac --arms auxiliary,oracle,vice --seeds 2, --offline-per-seed \
  --offline runs/f28/core2 --out runs/f28/core2c --results results/fig4_stages --num-cpus 1 &
(taskset -c 1 cfpred experiment fig4 --panel B_sac --arms terminal,auxiliary_literal --seeds 2, --offline-per-seed \
  --offline runs/f28/core2 --out runs/f28/core2d --results results/fig4_stages --num-cpus 1
taskset -c 1 cfpred experiment fig4 --panel C --arms terminal,auxiliary_literal --seeds 1, --offline-per-seed \
  --offline runs/f28/core1 --out runs/f28/core1c --results results/fig4_stages --num-cpus 1) &
wait
# and panel B_sac on stage 3 begun at the session's end: its auxiliary arm (done), its oracle arm stopped at 40k steps
# (its checkpoint in runs/f28/core3d; the same command resumes it):
taskset -c 1 cfpred experiment fig4 --panel B_sac --arms auxiliary --seeds 3, --offline-per-seed \
  --offline runs/f28/core3 --out runs/f28/core3c --results results/fig4_stages --num-cpus 1 &
taskset -c 0 cfpred experiment fig4 --panel B_sac --arms oracle --seeds 3, --offline-per-seed \
  --offline runs/f28/core3 --out runs/f28/core3d --results results/fig4_stages --num-cpus 1 &
wait
# 2026-12-25, an eighth session on a fresh machine of another kind (lscpu: AMD EPYC): stages 3 and 4 built again,
# one per core, gave other GVFs than the sixth session's (stage 3: 16acec689e644040, not 722b8ea4359a409f; stage 4:
# 468b130b2e4a20c9, not d87e27d2104e114b), so panel B_sac's seeds 3 and 4 learn on these builds (panel B's, C's and
# D's seeds 3 and 4 stay on the first ones): stage 3's auxiliary arm of the seventh session, on the first build, was
# taken out of results (it is in git history, 25c354d) and run again here. From a snapshot of the code of 25c354d:
for S in 3 4; do  # (stage 3's arms in two jobs, its auxiliary arm after the other four)
  taskset -c $((S - 3)) cfpred experiment fig4 --panel B_sac --seeds $S, --offline-per-seed \
    --out runs/f28/core$S --results results/fig4_stages --num-cpus 1 &
done
wait
# and each new build's GVF scored as the first builds were (offline_S_rebuilt_gvf.txt):
for S in 3 4; do
  cfpred eval-gvf --model runs/f28/core$S/offline_$S/gvf --dataset runs/f28/core$S/offline_$S/dataset \
    --states 100 --rollouts 16 --horizon 100 --seed $S --json > results/fig4_stages/offline_${S}_rebuilt_gvf.txt
done
# and why the builds differ: 200 GVF steps on stage 3's dataset, on one machine, by torch's CPU kernels
# (ATEN_CPU_CAPABILITY); printed here: avx2 301f01c59ed6b8c1 twice, default 5f41f538b2b6639e (AVX2 is this
# machine's own choice), so a GVF is bit for bit the same on one kind of kernels and another on another:
for cap in avx2 avx2 default; do
  rm -rf /tmp/gvf_$cap
  ATEN_CPU_CAPABILITY=$cap taskset -c 0 cfpred train-gvf --dataset runs/f28/core3/offline_3/dataset --out /tmp/gvf_$cap \
    --steps 200 > /dev/null
  echo "$cap $(sha256sum /tmp/gvf_$cap/model.pt | cut -c1-16)"
done
# and panel A's psi and classifier arms on stage 3's second build, one per core, from a snapshot of the code of
# 4753353 (its classifier trained into offline_3/classifier first; true_pose was begun and stopped at the session's end):
taskset -c 1 cfpred experiment fig4 --panel A --arms psi --seeds 3, --offline-per-seed --offline runs/f28/core3 \
  --out runs/f28/core3a --results results/fig4_stages --num-cpus 1 &
taskset -c 0 cfpred experiment fig4 --panel A --arms classifier --seeds 3, --offline-per-seed --offline runs/f28/core3 \
  --out runs/f28/core3b --results results/fig4_stages --num-cpus 1 &
wait

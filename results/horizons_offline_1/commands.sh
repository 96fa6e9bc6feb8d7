#!/bin/bash
# Issue 27: the horizon drop that hurt (gamma 0.95) on a second offline stage (paper profile, pipeline seed 1).
cd /work/main
export PYTHONPATH=/tmp/snap_h3/src OMP_NUM_THREADS=1 MUJOCO_GL=egl
C="taskset -c 0 .venv/bin/cfpred -q"
O=runs/horizons_s1/offline
echo "$(date +%T) collect"
$C collect --out $O/dataset --transitions-per-controller 20000 --seed 1 > runs/horizons_s1/collect.log 2>&1 || exit 1
echo "$(date +%T) train-gvf"
$C train-gvf --dataset $O/dataset --out $O/gvf --steps 10000 --seed 1 --checkpoint-interval 1000 > runs/horizons_s1/gvf.log 2>&1 || exit 1
P="--gvf $O/gvf --prior-data $O/dataset --steps 50000 --seed 0 --algo crossq --train-freq 4 --gradient-steps 8 --checkpoint-interval 5000"
for arm in no_0.95 all; do
  echo "$(date +%T) start $arm"
  g=""; [ $arm = no_0.95 ] && g="--psi-gammas 0,0.5,0.9"
  $C train-policy --out runs/horizons_s1/$arm/seed_0 $P $g --json > runs/horizons_s1/$arm.log 2>&1
  echo "$(date +%T) end $arm rc=$?"
done
echo "$(date +%T) done"

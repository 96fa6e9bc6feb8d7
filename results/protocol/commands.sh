# The protocol runs of docs/real_robot.md, "Success labels 5 mm deeper" (2026-12-24), on the paper profile with
# its handover mix (PROFILES["paper"] since bc13d0f). Each run's OUT is runs/p30/NAME; the other online seeds
# copy their arm's offline stages (target.json, dataset, gvf, classifiers, timeline.json) into their OUT first,
# as ProtocolJob.policy_seed says. The labels at 20 mm were the protocol's default when these ran (--label-depth
# 0.02 now). The runs archived before this file have their commands in the docs' sections that report them;
# their offline stages predate the handover mix and the label depth (labels at 20 mm).
arm() {  # ARM: the results name; OUT: under runs/p30; DEPTH: the labels' depth (m)
    local arm=$1 out=$2 depth=$3
    cfpred experiment protocol --out runs/p30/$out --seed 0 --label-depth $depth --results results/protocol/$arm
    for seed in 1 2 3; do
        cfpred experiment protocol --out runs/p30/${out}_policy_seed$seed --seed 0 --policy-seed $seed \
            --label-depth $depth --results results/protocol/${arm}_policy_seed$seed
    done
}
arm handover_mix_baseline baseline 0.02
arm label_depth_25mm label_depth_25mm 0.025
# The section's tables and figure:
cfpred experiment protocol-report --results results/protocol --plot docs/fig6_label_depth.png --runs \
    handover_mix_baseline,handover_mix_baseline_policy_seed1,handover_mix_baseline_policy_seed2,handover_mix_baseline_policy_seed3,label_depth_25mm,label_depth_25mm_policy_seed1,label_depth_25mm_policy_seed2,label_depth_25mm_policy_seed3

# docs/real_robot.md, "Offline runs at drawn grasps; a GVF without the joints" (2026-12-24): OUT under runs/p31.
# The labels at 25 mm on a second offline stage (seed 1), the comparison for the arms below at that seed:
cfpred experiment protocol --out runs/p31/label_depth_25mm_seed1 --seed 1 --results results/protocol/label_depth_25mm_offline_seed1
# Offline runs at drawn grasps (offline stage seed 0, as label_depth_25mm's), then another online seed on it (its OUT
# holds a copy of runs/p31/drawn_grasps' target.json, dataset, gvf, classifiers and timeline.json first):
cfpred experiment protocol --out runs/p31/drawn_grasps --seed 0 --drawn-grasps --results results/protocol/drawn_grasps
cfpred experiment protocol --out runs/p31/drawn_grasps_policy_seed1 --seed 0 --policy-seed 1 --drawn-grasps \
    --results results/protocol/drawn_grasps_policy_seed1
# The GVF and prior data of drawn_grasps with label_depth_25mm's classifier pair (taught grasp): target.json, dataset,
# gvf and timeline.json copied from runs/p31/drawn_grasps, classifiers from runs/p30/label_depth_25mm, into the OUT:
cfpred experiment protocol --out runs/p31/drawn_gvf_taught_pair --seed 0 --drawn-grasps --results results/protocol/drawn_gvf_taught_pair
cfpred experiment protocol --out runs/p31/drawn_gvf_taught_pair_policy_seed1 --seed 0 --policy-seed 1 --drawn-grasps \
    --results results/protocol/drawn_gvf_taught_pair_policy_seed1  # its offline stages copied from the run above
# A GVF that does not read the joints, on label_depth_25mm's dataset and pair (target.json, dataset and
# classifiers copied from runs/p30/label_depth_25mm into the OUT first; its GVF is trained anew):
cfpred experiment protocol --out runs/p31/gvf_no_joints --seed 0 --no-gvf-joints --results results/protocol/gvf_no_joints
for seed in 1 2; do  # each OUT holds a copy of runs/p31/gvf_no_joints' offline stages first
    cfpred experiment protocol --out runs/p31/gvf_no_joints_policy_seed$seed --seed 0 --policy-seed $seed \
        --no-gvf-joints --results results/protocol/gvf_no_joints_policy_seed$seed
done
# How far each GVF's psi follows a slot moved 1 cm (results/slot_following/NAME.json, NAME the OUT's name):
cfpred experiment slot-following --run runs/p30/label_depth_25mm --run runs/p31/gvf_no_joints --run runs/p31/drawn_grasps
for run in runs/p30/label_depth_25mm runs/p31/gvf_no_joints runs/p31/drawn_grasps; do  # gvf_precision.txt
    cfpred experiment gvf-precision $run/gvf $run/dataset
done
# The section's table:
cfpred experiment protocol-report --results results/protocol --runs \
    label_depth_25mm,label_depth_25mm_policy_seed1,label_depth_25mm_offline_seed1,drawn_grasps,drawn_grasps_policy_seed1,drawn_gvf_taught_pair,drawn_gvf_taught_pair_policy_seed1,gvf_no_joints,gvf_no_joints_policy_seed1,gvf_no_joints_policy_seed2

# docs/real_robot.md, "The re-grasp by the workcell's fingers; a GVF without the joints at drawn grasps" (2026-12-24):
# OUT under runs/p32. The grasp changes of the online stage by the workcell's fingers, on label_depth_25mm's offline
# stages (target.json, dataset, gvf, classifiers and timeline.json copied from runs/p30/label_depth_25mm first):
cfpred experiment protocol --out runs/p32/gripper_grasps --seed 0 --gripper-grasps --results results/protocol/gripper_grasps
for seed in 1 2 3; do  # label_depth_25mm's offline stages copied into each OUT, as above
    cfpred experiment protocol --out runs/p32/gripper_grasps_policy_seed$seed --seed 0 --policy-seed $seed \
        --gripper-grasps --results results/protocol/gripper_grasps_policy_seed$seed
done
# drawn_gvf_taught_pair's online seeds 2 and 3 (each OUT holds a copy of runs/p31/drawn_gvf_taught_pair's offline stages):
for seed in 2 3; do
    cfpred experiment protocol --out runs/p31/drawn_gvf_taught_pair_policy_seed$seed --seed 0 --policy-seed $seed \
        --drawn-grasps --results results/protocol/drawn_gvf_taught_pair_policy_seed$seed
done
# A GVF without the joints trained on drawn_grasps' dataset (target.json and dataset copied from runs/p31/drawn_grasps),
# with label_depth_25mm's classifier pair (taught grasp; copied from runs/p30/label_depth_25mm):
cfpred experiment protocol --out runs/p32/drawn_no_joints --seed 0 --drawn-grasps --no-gvf-joints \
    --results results/protocol/drawn_no_joints
cfpred experiment protocol --out runs/p32/drawn_no_joints_policy_seed1 --seed 0 --policy-seed 1 --drawn-grasps \
    --no-gvf-joints --results results/protocol/drawn_no_joints_policy_seed1  # drawn_no_joints' offline stages copied
# Its GVF's slot-following and precision (results/slot_following/drawn_no_joints.json; appended to gvf_precision.txt):
cfpred experiment slot-following --run runs/p32/drawn_no_joints
cfpred experiment gvf-precision runs/p32/drawn_no_joints/gvf runs/p32/drawn_no_joints/dataset
# The section's figures:
cfpred experiment protocol-report --results results/protocol --runs \
    label_depth_25mm,label_depth_25mm_policy_seed1,label_depth_25mm_policy_seed2,label_depth_25mm_policy_seed3,gripper_grasps,gripper_grasps_policy_seed1,gripper_grasps_policy_seed2,gripper_grasps_policy_seed3,drawn_no_joints,drawn_no_joints_policy_seed1,drawn_gvf_taught_pair,drawn_gvf_taught_pair_policy_seed1,drawn_gvf_taught_pair_policy_seed2,drawn_gvf_taught_pair_policy_seed3

# docs/real_robot.md, "Offline runs at moved slots; the pair's own runs; a lower entropy target" (2026-12-24):
# OUT under runs/p33. Offline runs with the slot moved by up to 15 mm, the target moved with it (the GVF reads the
# joints; the online stage at the taught slot), on offline stage 0, and another online seed on it (its target.json,
# dataset, gvf, classifiers and timeline.json copied into the OUT first):
cfpred experiment protocol --out runs/p33/offline_slot_15mm_o0 --seed 0 --offline-slot-shift 0.015 \
    --results results/protocol/offline_slot_15mm
cfpred experiment protocol --out runs/p33/offline_slot_15mm_o0_policy_seed1 --seed 0 --policy-seed 1 \
    --offline-slot-shift 0.015 --results results/protocol/offline_slot_15mm_policy_seed1
# The same offline stage (target.json, dataset, gvf and timeline.json of runs/p33/offline_slot_15mm_o0 copied into the
# OUT) with the pair on its own runs at the taught grasp and slot; seeds 1 and 2's OUTs also hold seed 0's
# pair_dataset, classifiers and timeline.json:
cfpred experiment protocol --out runs/p33/offline_slot_15mm_taught_pair --seed 0 --offline-slot-shift 0.015 \
    --pair-runs taught --results results/protocol/offline_slot_15mm_taught_pair
for seed in 1 2; do
    cfpred experiment protocol --out runs/p33/offline_slot_15mm_taught_pair_policy_seed$seed --seed 0 --policy-seed $seed \
        --offline-slot-shift 0.015 --pair-runs taught \
        --results results/protocol/offline_slot_15mm_taught_pair_policy_seed$seed
done
# The whole design on offline stage 1, one job:
cfpred experiment protocol --out runs/p33/offline_slot_15mm_taught_pair_o1 --seed 1 --offline-slot-shift 0.015 \
    --pair-runs taught --results results/protocol/offline_slot_15mm_taught_pair_offline_seed1
# The GVF's slot-following and precision (results/slot_following/offline_slot_15mm.json, the OUT's name shortened;
# appended to gvf_precision.txt):
cfpred experiment slot-following --run runs/p33/offline_slot_15mm_o0
cfpred experiment gvf-precision runs/p33/offline_slot_15mm_o0/gvf runs/p33/offline_slot_15mm_o0/dataset
# drawn_gvf_taught_pair's offline stages (runs/p31/drawn_gvf_taught_pair's target.json, dataset, gvf, classifiers and
# timeline.json copied into each OUT) with the policy's entropy target at -14 (the default: -7), 2 online seeds:
for seed in 0 1; do
    cfpred experiment protocol --out runs/p33/drawn_pair_entropy14_policy_seed$seed --seed 0 --policy-seed $seed \
        --drawn-grasps --target-entropy -14 \
        --results results/protocol/drawn_gvf_taught_pair_entropy_14$([ $seed = 0 ] || echo _policy_seed$seed)
done
# The section's figures (and each run's per-20k table, for the torque stops):
cfpred experiment protocol-report --results results/protocol --runs \
    offline_slot_15mm,offline_slot_15mm_policy_seed1,offline_slot_15mm_taught_pair,offline_slot_15mm_taught_pair_policy_seed1,offline_slot_15mm_taught_pair_policy_seed2,offline_slot_15mm_taught_pair_offline_seed1
cfpred experiment protocol-report --results results/protocol --runs \
    drawn_gvf_taught_pair,drawn_gvf_taught_pair_policy_seed1,drawn_gvf_taught_pair_entropy_14,drawn_gvf_taught_pair_entropy_14_policy_seed1

# docs/real_robot.md, "Drawn grasps and moved slots in one job; a safety stop as a failure" (2026-12-24):
# OUT under runs/p34. Offline runs at drawn grasps with the slot moved by up to 15 mm, the pair on its own runs at
# the taught grasp and slot (its pair_dataset, classifiers, target.json and their timeline entries hard-linked from
# runs/p33/offline_slot_15mm_taught_pair and runs/p33/offline_slot_15mm_taught_pair_o1 first), on offline stages 0
# and 1; then more online seeds on stage 0 (target.json, timeline.json, dataset, gvf, pair_dataset and classifiers of
# runs/p34/combo_o0 linked into each OUT):
cfpred experiment protocol --out runs/p34/combo_o0 --seed 0 --drawn-grasps --offline-slot-shift 0.015 --pair-runs taught \
    --results results/protocol/drawn_slot_15mm_taught_pair
cfpred experiment protocol --out runs/p34/combo_o1 --seed 1 --drawn-grasps --offline-slot-shift 0.015 --pair-runs taught \
    --results results/protocol/drawn_slot_15mm_taught_pair_offline_seed1
for seed in 1 2; do
    cfpred experiment protocol --out runs/p34/combo_o0_policy_seed$seed --seed 0 --policy-seed $seed --drawn-grasps \
        --offline-slot-shift 0.015 --pair-runs taught --results results/protocol/drawn_slot_15mm_taught_pair_policy_seed$seed
done
# The same offline stages (linked as above) with a safety stop or reflex as a failure, reward -10:
cfpred experiment protocol --out runs/p34/combo_o0_stop10_policy_seed0 --seed 0 --policy-seed 0 --drawn-grasps \
    --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 --results results/protocol/drawn_slot_15mm_taught_pair_stop10
cfpred experiment protocol --out runs/p34/combo_o1_stop10_policy_seed0 --seed 1 --policy-seed 0 --drawn-grasps \
    --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 \
    --results results/protocol/drawn_slot_15mm_taught_pair_stop10_offline_seed1
for seed in 1 2; do
    cfpred experiment protocol --out runs/p34/combo_o0_stop10_policy_seed$seed --seed 0 --policy-seed $seed --drawn-grasps \
        --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 \
        --results results/protocol/drawn_slot_15mm_taught_pair_stop10_policy_seed$seed
done
# The section's figures (and each run's per-20k table, for the torque stops):
cfpred experiment protocol-report --results results/protocol --runs \
    drawn_slot_15mm_taught_pair,drawn_slot_15mm_taught_pair_policy_seed1,drawn_slot_15mm_taught_pair_policy_seed2,drawn_slot_15mm_taught_pair_offline_seed1,drawn_slot_15mm_taught_pair_stop10,drawn_slot_15mm_taught_pair_stop10_policy_seed1,drawn_slot_15mm_taught_pair_stop10_policy_seed2,drawn_slot_15mm_taught_pair_stop10_offline_seed1
# Where the policies meet the safety monitor (results/policy_stops/tables.md):
cfpred experiment policy-stops runs/p33/offline_slot_15mm_taught_pair/policy
for run in runs/p31/drawn_gvf_taught_pair runs/p33/offline_slot_15mm_taught_pair runs/p34/combo_o0 runs/p34/combo_o0_stop10_policy_seed0; do
    cfpred experiment policy-stops $run/policy --drawn-grasps
done
# Offline stage 1's other online seed each way (runs/p34/combo_o1's stages linked in), so that every run has its pair:
cfpred experiment protocol --out runs/p34/combo_o1_policy_seed0 --seed 1 --policy-seed 0 --drawn-grasps \
    --offline-slot-shift 0.015 --pair-runs taught --results results/protocol/drawn_slot_15mm_taught_pair_offline_seed1_policy_seed0
cfpred experiment protocol --out runs/p34/combo_o1_stop10_policy_seed1 --seed 1 --policy-seed 1 --drawn-grasps \
    --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 \
    --results results/protocol/drawn_slot_15mm_taught_pair_stop10_offline_seed1_policy_seed1
cfpred experiment protocol-report --results results/protocol --runs \
    drawn_slot_15mm_taught_pair_offline_seed1,drawn_slot_15mm_taught_pair_stop10_offline_seed1_policy_seed1,drawn_slot_15mm_taught_pair_offline_seed1_policy_seed0,drawn_slot_15mm_taught_pair_stop10_offline_seed1

# docs/real_robot.md, "Labels at 30 mm; the pair's confidence in its calls" (2026-12-24): the design above with
# a safety stop as a failure and the offline runs' success labels at 30 mm (--label-depth 0.03; 25 mm above), offline
# stage 0 (OUT under runs/p29), online seeds 0-3 (seeds 1-3 on seed 0's target.json, timeline.json, dataset, gvf,
# pair_dataset and classifiers, hard-linked into each OUT). Seeds 1-3 ran with the code that logs call_confidence.
cfpred experiment protocol --out runs/p29/label30_o0_stop10 --seed 0 --drawn-grasps --offline-slot-shift 0.015 \
    --pair-runs taught --stop-penalty 10 --label-depth 0.03 --results results/protocol/drawn_slot_15mm_taught_pair_stop10_label30
for seed in 1 2 3; do
    cfpred experiment protocol --out runs/p29/label30_o0_stop10_policy_seed$seed --seed 0 --policy-seed $seed \
        --drawn-grasps --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 --label-depth 0.03 \
        --results results/protocol/drawn_slot_15mm_taught_pair_stop10_label30_policy_seed$seed
done
# The same design on offline stage 1 (online seed 1; 2026-12-24, on a fresh machine):
cfpred experiment protocol --out runs/p29/label30_o1_stop10 --seed 1 --drawn-grasps --offline-slot-shift 0.015 \
    --pair-runs taught --stop-penalty 10 --label-depth 0.03 --results results/protocol/drawn_slot_15mm_taught_pair_stop10_label30_offline_seed1
# docs/real_robot.md, "A harder stop penalty; a lower entropy target at 30 mm" (2026-12-24): the 30 mm design with
# the stop at reward -20 (offline stage 0, online seed 0, its offline stages built again: GVF hash efad75e571a24f28
# as the stop-10 run's; offline stage 1, online seed 1, on runs/p29/label30_o1_stop10's offline stages, hard-linked),
# and at -10 with --target-entropy -14 (offline stage 0, online seeds 0-3, on the rebuilt stage 0, hard-linked):
cfpred experiment protocol --out runs/p29/label30_o0_stop20_policy_seed0 --seed 0 --drawn-grasps --offline-slot-shift 0.015 \
    --pair-runs taught --stop-penalty 20 --label-depth 0.03 --results results/protocol/drawn_slot_15mm_taught_pair_stop20_label30
cfpred experiment protocol --out runs/p29/label30_o1_stop20_policy_seed1 --seed 1 --policy-seed 1 --drawn-grasps \
    --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 20 --label-depth 0.03 \
    --results results/protocol/drawn_slot_15mm_taught_pair_stop20_label30_offline_seed1
for seed in 0 1 2 3; do
    cfpred experiment protocol --out runs/p29/label30_o0_stop10_e14_policy_seed$seed --seed 0 --policy-seed $seed \
        --drawn-grasps --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 --label-depth 0.03 \
        --target-entropy -14 --results results/protocol/drawn_slot_15mm_taught_pair_stop10_label30_entropy_14$( [ $seed != 0 ] && echo _policy_seed$seed)
done
# docs/real_robot.md, "Where psi was when the 30 mm design's policies missed the hole" (2026-12-25): the finished
# policies of the 30 mm design still on this machine replayed, 100 episodes each, with psi's scatter at the entrance
# (results/policy_stops/tables.md, the section of that date):
for run in label30_o0_stop20_policy_seed0 label30_o0_stop10_e14_policy_seed0 label30_o0_stop10_e14_policy_seed1 \
    label30_o1_stop10 label30_o1_stop20_policy_seed1; do
    cfpred experiment policy-stops runs/p29/$run/policy --drawn-grasps --episodes 100
done
for run in label30_o0_stop20_policy_seed0 label30_o1_stop10; do
    cfpred experiment policy-stops runs/p29/$run/policy --taught-grasp --episodes 100
done
# The 30 mm design on offline stage 1, online seeds 0 and 2 (2026-12-25; runs/p29/label30_o1_stop10's offline stages,
# hard-linked into each OUT):
for seed in 0 2; do
    cfpred experiment protocol --out runs/p29/label30_o1_stop10_policy_seed$seed --seed 1 --policy-seed $seed \
        --drawn-grasps --offline-slot-shift 0.015 --pair-runs taught --stop-penalty 10 --label-depth 0.03 \
        --results results/protocol/drawn_slot_15mm_taught_pair_stop10_label30_offline_seed1_policy_seed$seed
done
# Twice the online budget (2026-12-25): offline stage 1's three online seeds of the 30 mm design continued from
# their finished 100k steps to 200k (`--steps 200000` on the same OUT: the online stage goes on from the checkpoint
# at its end; each 100k policy copied to OUT/policy_100k first), one run per core:
for seed in 0 1 2; do
    run=runs/p29/label30_o1_stop10$( [ $seed != 1 ] && echo _policy_seed$seed)
    name=drawn_slot_15mm_taught_pair_stop10_label30_offline_seed1$( [ $seed != 1 ] && echo _policy_seed$seed)
    cp -a $run/policy $run/policy_100k
    cfpred experiment protocol --out $run --seed 1 --policy-seed $seed --drawn-grasps --offline-slot-shift 0.015 \
        --pair-runs taught --stop-penalty 10 --label-depth 0.03 --steps 200000 --results results/protocol/${name}_steps200k
done
# The best evaluated policy (2026-12-25): stage 1's three online seeds of the 30 mm design trained again with each
# evaluation's actor kept in the checkpoint (seed 0's first 100k steps with the code of fae42bc, the rest with 44c5868's:
# the same trainer, 44c5868's Fig. 7 rows also the depths of insertions not called), into fresh OUTs holding runs/p29/label30_o1_stop10's
# offline stages (hard-linked). The 100k and 200k runs' episodes.csv are byte for byte the committed ones (cmp), so
# their final policies' Fig. 7 figures are those above; then the Fig. 7 trials of the best evaluated policy at each:
for seed in 0 1 2; do
    name=drawn_slot_15mm_taught_pair_stop10_label30_offline_seed1$( [ $seed != 1 ] && echo _policy_seed$seed)
    out=runs/p29/kept_o1_seed$seed
    mkdir -p $out
    for part in dataset pair_dataset gvf classifiers target.json timeline.json; do
        cp -al runs/p29/label30_o1_stop10/$part $out/$part
    done
    args="--out $out --seed 1 --policy-seed $seed --drawn-grasps --offline-slot-shift 0.015 --pair-runs taught \
        --stop-penalty 10 --label-depth 0.03"
    cfpred experiment protocol $args
    cmp $out/policy/episodes.csv results/protocol/$name/policy/episodes.csv
    cfpred experiment protocol $args --kept-policy best-evaluated --results results/protocol/${name}_best_evaluated
    cfpred experiment protocol $args --steps 200000
    cmp $out/policy/episodes.csv results/protocol/${name}_steps200k/policy/episodes.csv
    cfpred experiment protocol $args --steps 200000 --kept-policy best-evaluated \
        --results results/protocol/${name}_steps200k_best_evaluated
done
# and the Fig. 7 trials of seed 0's final policy at 200k again with 44c5868's rows, for the depths of its insertions
# the pair did not call (results/protocol_depths/, the table and one JSON line):
cfpred evaluate-scenarios --run runs/p29/kept_o1_seed0/policy --seed 1 --json \
    > results/protocol_depths/label30_offline_seed1_policy_seed0_steps200k_final.txt

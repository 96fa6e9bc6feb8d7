# The labelling rounds of docs/real_robot.md, "Labels at drawn grasps, a moving slot, the gripper" (2026-12-22):
# each file is a round's OUT/grasp_labels/round_R/round.json. The offline stages are runs/p29/fixed's
# (`cfpred experiment protocol --out runs/p29/fixed --seed 0`), copied into each directory first. They ran
# before the paper profile's handover mix and with the offline labels at 20 mm (`--label-depth 0.02` today).
# labelled_2x100: labels at their own weight (--label-fraction 0), run before the rounds had a time limit
# (code of this session before its fix): the command below now bounds the rounds' episodes and gives other rounds.
cfpred experiment protocol --out runs/p29/labelled_2x100 --seed 0 --label-rounds 2 --label-fraction 0 \
    --results results/protocol/labelled_2x100
# labelled_weighted: the rounds with the training episodes' time limit, a quarter of each minibatch from the labels.
cfpred experiment protocol --out runs/p29/labelled_weighted --seed 0 --label-rounds 2 \
    --results results/protocol/labelled_weighted
# The other arms of the section: the baseline (archived from runs/p29/fixed) and the moving slot.
cfpred experiment protocol --out runs/p29/fixed --seed 0 --results results/protocol/fixed_slot_baseline
cfpred experiment protocol --out runs/p29/slot_shift_5mm --seed 0 --slot-shift 0.005 --results results/protocol/slot_shift_5mm

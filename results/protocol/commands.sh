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

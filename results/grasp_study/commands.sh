# What the simulated workcell's fingers do to the pegs it feeds them (docs/real_robot.md, "The re-grasp by the
# workcell's fingers"): 200 grasps, seed 0.
cfpred experiment grasp-study --draws 200 --seed 0 > results/grasp_study/grasp_study.txt

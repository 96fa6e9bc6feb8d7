#!/bin/bash
# Issue 27's time target: the whole paper pipeline (collect, GVF, its evaluation, 100k online steps with the learner
# on the second core, report) on the 2 idle cores of the project's machine, on a pipeline seed no run had used.
# 2026-12-25, the code of e03843c; time_v.txt is GNU time's figures of the whole command.
MUJOCO_GL=egl /usr/bin/time -v cfpred pipeline --profile paper --seed 10 --out runs/p27/paper_seed10
# The stage times and the learning: results/paper_pipeline/seed_10/pipeline_summary.json ("stage_seconds", "policy").

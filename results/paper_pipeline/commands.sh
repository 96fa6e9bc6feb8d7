#!/bin/bash
# Issue 27's time target: the whole paper pipeline (collect, GVF, its evaluation, 100k online steps with the learner
# on the second core, report) on the 2 idle cores of the project's machine, on a pipeline seed no run had used.
# 2026-12-25, the code of e03843c; time_v.txt is GNU time's figures of the whole command.
MUJOCO_GL=egl /usr/bin/time -v cfpred pipeline --profile paper --seed 10 --out runs/p27/paper_seed10
# The stage times and the learning: results/paper_pipeline/seed_10/pipeline_summary.json ("stage_seconds", "policy").
# 2026-12-25, a later session on the same machine, the code of 74d356f (collection helpers, the dataset handed to the
# online stage, the learner started first, index_select batches), the same seed, nothing else running, twice:
MUJOCO_GL=egl /usr/bin/time -v cfpred pipeline --profile paper --seed 10 --out runs/p27/paper_seed10_b  # seed_10_b
MUJOCO_GL=egl /usr/bin/time -v cfpred pipeline --profile paper --seed 10 --out runs/p27/paper_seed10_c  # seed_10_c
# Both gave seed_10's dataset (its episodes' digests), GVF (model.pt's SHA-256 ff0535eef555f21f...) and episodes.csv:
#   cmp results/paper_pipeline/seed_10/episodes.csv results/paper_pipeline/seed_10_b/episodes.csv
# The collection alone, one process against two (results/bench/collect_2_cores.txt):
cfpred bench collect --steps 5000 --json

# The Monte-Carlo run of the results table (issue 9, issue 14's traps) as a campaign
# (issue 18): `make montecarlo` runs it, `bench/montecarlo N --trap M` runs it with its
# counts set. The plan is bench/montecarlo's (apf_explorer.bench.montecarlo.plan_runs):
# per run a world seed, a noise seed and the id searched (one of the three, or the
# absent id one time in ten) drawn from one master seed; trap worlds cycle through the
# trap variants. Scored as bench/montecarlo always has (score_run: mission_checks'
# outcome, room, home and contacts on ground truth, plus the trap's timing).
name: montecarlo
scoring: ../config/montecarlo.yaml   # the generator's worlds and the bench section's checks
keep: failed                         # a successful run's folder (bag, world) is deleted
goals: true                          # success rate >= goal_rate, every trap run, no contact
worlds:
  - montecarlo: {random: 20, traps: 2, seed: 0}

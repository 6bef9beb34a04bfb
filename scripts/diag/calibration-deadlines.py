#!/usr/bin/env python3
# Issue 13, twelfth round: do practice's rehearsals succeed less than imitation because some of
# them had less time? Per world of an `experiment calibration --worlds` output, splits the
# rehearsals that started on the previous goal (as heard) into those whose deadline is at least the
# (run, pair) cell's median time available in imitation minus 0.02 s, and the shorter ones, and
# prints each group's size, oracle success (`oracle_played_goal`, diagnosis only) and raw forecast
# beside imitation's attempts with the body model.
# Usage: python3 scripts/diag/calibration-deadlines.py OUT_DIR [OUT_DIR …]
import csv, glob, os, statistics, sys


def mean(rows, key):
    return sum(float(r[key]) for r in rows) / len(rows) if rows else float('nan')


for base in sys.argv[1:]:
    for world in sorted(glob.glob(os.path.join(base, 'world-*')), key=lambda p: int(p.rsplit('-', 1)[1])):
        practice = [r for r in csv.DictReader(open(os.path.join(world, 'practice_forecasts.csv')))
                    if r['rehearsal'] == '1' and r['from_previous_goal'] == '1']
        attempts = [a for a in csv.DictReader(open(os.path.join(world, 'attempts.csv'))) if a['body_model'] == '1']
        near, short = [], []
        for run, goal in sorted({(a['run'], a['to']) for a in attempts}):
            median = statistics.median(float(a['time_available_s']) for a in attempts
                                       if a['run'] == run and a['to'] == goal)
            for r in practice:
                if r['run'] == run and r['goal'] == goal:
                    (near if float(r['deadline_s']) >= median - 0.02 else short).append(r)
        print(f"{world}: imitation n {len(attempts)} success {mean(attempts, 'success'):.3f} "
              f"raw {mean(attempts, 'estimated'):.3f} | rehearsals at its deadlines n {len(near)} "
              f"success {mean(near, 'oracle_played_goal'):.3f} raw {mean(near, 'estimated'):.3f} | "
              f"shorter n {len(short)} success {mean(short, 'oracle_played_goal'):.3f} raw {mean(short, 'estimated'):.3f}")

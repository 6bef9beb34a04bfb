#!/usr/bin/env python3
"""Draws a fresh test set for issue 12's bars at random (os.urandom), by the rule fixed before any
result: three goal sets of the unimodal keyboard, 3-5 sounds each (notes C-B, durations 0.5/1/2 s),
the first with all three durations; a draw with a repeated sound or a goal set already in the
repository is redrawn; 6-digit seeds for progress, the multimodal run, strategies and calibration,
and three body seeds. Prints the set as JSON (and writes it to the file given, if any)."""
import json, random, subprocess, sys

rng = random.SystemRandom()
used = subprocess.run(['git', 'grep', '-h', '-o', '-E', '([A-G]:[0-9.]+ ){2,4}[A-G]:[0-9.]+'],
                      capture_output=True, text=True).stdout.split('\n')
used = {u.strip() for u in used if u.strip()}
goal_sets = []
while len(goal_sets) < 3:
    k = rng.randint(3, 5)
    sounds = [f"{rng.choice('CDEFGAB')}:{rng.choice(['0.5', '1', '2'])}" for _ in range(k)]
    goals = ' '.join(sounds)
    if len(set(sounds)) < k or goals in used or goals in goal_sets:
        continue
    if not goal_sets and len({s.split(':')[1] for s in sounds}) < 3:
        continue
    goal_sets.append(goals)
seed = lambda: rng.randint(100000, 999999)
out = {'goal_sets': goal_sets, 'progress_seed': seed(), 'multimodal_seed': seed(), 'strategies_seed': seed(),
       'calibration_seed': seed(), 'body_seeds': [seed(), seed(), seed()]}
text = json.dumps(out, indent=1)
if len(sys.argv) > 1:
    open(sys.argv[1], 'w').write(text + '\n')
print(text)

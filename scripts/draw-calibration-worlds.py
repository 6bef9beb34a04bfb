#!/usr/bin/env python3
# Usage (from the repository root): python3 scripts/draw-calibration-worlds.py NAME ABOUT OUT.json
# Draws a fresh calibration test set at random (os.urandom), by the rule fixed before any result:
# 3 multimodal + 3 unimodal worlds, 3-5 sounds each, notes C-B, durations 0.5/1/2 s, 6-digit
# seeds; a draw with a repeated sound or a goal set already in the repository is redrawn.
import json, os, random, subprocess, sys
rng = random.SystemRandom()
used = subprocess.run(['git', '-C', '.', 'grep', '-h', '-o', '-E', '([A-G]:[0-9.]+ ){2,4}[A-G]:[0-9.]+'],
                      capture_output=True, text=True).stdout.split('\n')
used = {u.strip() for u in used if u.strip()}
worlds = []
for layout in ['multimodal', 'unimodal'] * 3:
    while True:
        k = rng.randint(3, 5)
        sounds = [f"{rng.choice('CDEFGAB')}:{rng.choice(['0.5', '1', '2'])}" for _ in range(k)]
        goals = ' '.join(sounds)
        if len(set(sounds)) == k and goals not in used:
            break
    worlds.append({'layout': layout, 'goals': goals, 'seed': rng.randint(100000, 999999)})
json.dump({'name': sys.argv[1], 'about': sys.argv[2], 'worlds': worlds}, open(sys.argv[3], 'w'), indent=2)
print(json.dumps(worlds, indent=1))

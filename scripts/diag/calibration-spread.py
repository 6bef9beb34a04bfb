#!/usr/bin/env python3
# Issue 13, tenth round: are the body model's calibrated deadline draws as wide as the real touches?
# Runs the calibration-decompose driver (scripts/diag/calibration-decompose.cc, built as its header
# says; oracle-side, for diagnosis only) on every run of every world of the given world sets, and
# compares, per pair with ≥ 10 attempts, the draws' mean distance from their own mean with the real
# touch's distance from that mean (equal in expectation if the draws were calibrated; a biased mean
# only makes the real distance larger). The driver replays each run with the experiment's method but
# not its exact random stream, so its runs are not byte-identical to the experiment's.
# Usage: python3 scripts/diag/calibration-spread.py DRIVER WORLDS.json [WORLDS.json …]
import concurrent.futures, json, math, re, statistics, subprocess, sys

driver, sets = sys.argv[1], sys.argv[2:]
jobs = [(str(w['seed']), str(r), w['goals'], w['layout'])
        for path in sets for w in json.load(open(path))['worlds'] for r in range(w.get('runs', 4))]
pattern = re.compile(r"n +(\d+) success ([\d.]+) raw ([\d.]+) .*draws' mean distance from their mean ([\d.]+) mm, "
                     r"real touch's ([\d.]+) mm, gmm draws' ([\d.]+) mm")


def replay(job):
    out = subprocess.run([driver, *job], capture_output=True, text=True, check=True).stdout
    return [pattern.search(line) for line in out.splitlines() if line.startswith('run ')]


rows = []
with concurrent.futures.ThreadPoolExecutor(2) as pool:
    for found in pool.map(replay, jobs):
        for m in found:
            if m and int(m[1]) >= 10 and float(m[5]) > 0:
                rows.append((int(m[1]), float(m[2]), float(m[3]), float(m[4]) / float(m[5]), float(m[6]) / float(m[5])))
ratios = sorted(r[3] for r in rows)
quart = lambda q: ratios[int(q * (len(ratios) - 1))]
print(f'{len(rows)} pairs of {len(jobs)} runs: calibrated draws / real touch distance, quartiles '
      f'{quart(0.25):.2f} {quart(0.5):.2f} {quart(0.75):.2f}; GMM draws median {statistics.median(r[4] for r in rows):.2f}')
for lo, hi in ((0, 0.74), (0.74, 1.35), (1.35, math.inf)):
    cell = [r for r in rows if lo <= r[3] < hi]
    n = sum(r[0] for r in cell)
    if n:
        print(f'  ratio in [{lo:.2f}, {hi:.2f}): {len(cell):3d} pairs, attempt-weighted raw forecast '
              f'{sum(r[0] * r[2] for r in cell) / n:.3f}, success {sum(r[0] * r[1] for r in cell) / n:.3f}')
off = [r for r in rows if abs(r[2] - r[1]) > 0.2]
print(f'  pairs whose raw forecast is off by > 0.2: {len(off)}; under-confident with draws wider than 1.35x: '
      f'{sum(1 for r in off if r[3] >= 1.35 and r[2] < r[1])}')

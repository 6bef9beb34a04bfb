#!/usr/bin/env python3
# Issue 13, ninth round: is the whole-sequence estimate's composition right? Per run (with the body
# model), the observed rate of whole repetitions against the product of the observed pair rates
# (what independent pairs would give) and the product of the announced pairs.
# Usage: python3 scripts/diag/calibration-sequences.py OUT [OUT …]  (OUT: an `experiment calibration
# --worlds` directory). Repetitions are rebuilt from attempts.csv: one starts at each attempt from
# goal 1 and succeeds when every pair in turn, back to goal 1, succeeds.
import collections, csv, glob, json, math, os, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_repetitions import repetitions  # noqa: E402


def attempts_by_run(path):
    runs = collections.defaultdict(list)
    for r in csv.DictReader(open(path)):
        if r['body_model'] == '1':
            runs[r['run']].append((int(r['from']), int(r['to']), int(r['success']), float(r['self_estimate'])))
    return runs


for d in sys.argv[1:]:
    rows = []  # (repetitions, observed rate, product of observed pair rates, product of announced)
    for path in sorted(glob.glob(d + '/world-*/attempts.csv')):
        n = len(json.load(open(path.replace('attempts.csv', 'summary.json')))['pairs'])
        for attempts in attempts_by_run(path).values():
            rates, announced = [], []
            for k in range(1, n + 1):
                cell = [(ok, e) for a, b, ok, e in attempts if a == k and b == k % n + 1]
                rates.append(sum(ok for ok, _ in cell) / len(cell) if cell else math.nan)
                announced.append(cell[0][1] if cell else math.nan)
            reps = repetitions([(a, b, ok) for a, b, ok, _ in attempts])
            if reps and not math.isnan(math.prod(rates)):
                rows.append((len(reps), sum(reps) / len(reps), math.prod(rates), math.prod(announced)))
    w = sum(r[0] for r in rows)
    mean = lambda i: sum(r[0] * r[i] for r in rows) / w
    print(f"{d}: {len(rows)} runs, observed repetitions {mean(1):.3f}, product of the observed pair rates {mean(2):.3f}, "
          f"product of the announced pairs {mean(3):.3f}")

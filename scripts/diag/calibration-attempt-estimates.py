#!/usr/bin/env python3
# Issue 13, fifteenth round (diagnosis): is the calibration lost in the recalibrated estimate of a
# plan, or in the announcement of a pair before imitation? For every world of the given
# `experiment calibration --worlds` outputs, the attempts with the body model are scored three ways
# against what was heard:
#   announced: the pair's announcement (attempts.csv `self_estimate`, what the bars score);
#   cell mean: each (run, pair) cell announces the mean of imitation's own per-attempt estimates in
#              it (known only after imitation: the best a per-pair constant built from them could do);
#   attempt:   imitation's own estimate of the plan it chose (`estimated`, made before the attempt,
#              knowing its start and its plan).
# Per world: pairwise Brier against the constant at the world's observed rate and the pairwise ECE
# (10 bins); "ok" when Brier < constant, Brier <= 0.20 and ECE <= 0.08 (the pairwise bars). The
# last lines count the worlds meeting them and the pooled Brier per output.
# Usage: python3 scripts/diag/calibration-attempt-estimates.py OUT [OUT …]
import collections, csv, glob, os, sys


def ece(ps, ys, bins=10):
    b = collections.defaultdict(lambda: [0, 0.0, 0])
    for p, y in zip(ps, ys):
        v = b[min(int(p * bins), bins - 1)]
        v[0] += 1
        v[1] += p
        v[2] += y
    return sum(abs(v[1] - v[2]) for v in b.values()) / len(ps)


names = ('announced', 'cell mean', 'attempt')
worlds_ok = collections.Counter()
for base in sys.argv[1:]:
    pooled = collections.Counter()
    for w in sorted(glob.glob(os.path.join(base, 'world-*'))):
        rows = [r for r in csv.DictReader(open(os.path.join(w, 'attempts.csv'))) if r['body_model'] == '1']
        if not rows:
            continue
        # An attempt imitation made without an estimate (estimated < 0) keeps the announcement.
        attempt = [float(r['estimated']) if float(r['estimated']) >= 0 else float(r['self_estimate']) for r in rows]
        cell = collections.defaultdict(list)
        for r, e in zip(rows, attempt):
            cell[(r['run'], r['to'])].append(e)
        mean = [sum(cell[(r['run'], r['to'])]) / len(cell[(r['run'], r['to'])]) for r in rows]
        announced = [float(r['self_estimate']) for r in rows]
        ys = [int(r['success']) for r in rows]
        rate = sum(ys) / len(ys)
        const = rate * (1 - rate)
        parts = []
        for name, ps in zip(names, (announced, mean, attempt)):
            brier = sum((p - y) ** 2 for p, y in zip(ps, ys)) / len(ys)
            e = ece(ps, ys)
            ok = brier < const and brier <= 0.2 and e <= 0.08
            worlds_ok[name] += ok
            pooled[name] += brier * len(ys)
            parts.append(f'{name} {brier:.4f} ece {e:.3f} {"ok" if ok else "--"}')
        pooled['n'] += len(ys)
        print(f'{w} constant {const:.4f} | ' + ' | '.join(parts))
    if pooled['n']:
        print(f'{base}: pooled Brier ' + ', '.join(f'{k} {pooled[k] / pooled["n"]:.4f}' for k in names))
print('worlds meeting the pairwise bars: ' + ', '.join(f'{k} {worlds_ok[k]}' for k in names))

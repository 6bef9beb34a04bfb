#!/usr/bin/env python3
# Diagnosis (seen world sets only). Issue 13, seventh round: per (run, pair) cell, how far the
# pairwise announcement and the attempts' own plans (mean estimated success) were from the observed
# success, attempt-weighted over the set (the "mean cell" line per output).
# Fifteenth round: is the calibration lost in the recalibrated estimate of a plan, or in the
# announcement of a pair before imitation? The attempts with the body model are also scored, per
# world, three ways against what was heard:
#   announced: the pair's announcement (attempts.csv `self_estimate`, what the bars score);
#   cell mean: each (run, pair) cell announces the mean of imitation's own per-attempt estimates in
#              it (known only after imitation: the best a per-pair constant built from them could do);
#   attempt:   imitation's own estimate of the plan it chose (`estimated`, made before the attempt,
#              knowing its start and its plan).
# Per world: pairwise Brier against the constant at the world's observed rate and the pairwise ECE
# (10 bins); "ok" when Brier < constant, Brier <= 0.20 and ECE <= 0.08 (the pairwise bars). The
# last line counts the worlds meeting them.
# Usage: python3 scripts/diag/calibration-plans.py OUT_DIR [OUT_DIR …]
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
        plans = collections.defaultdict(list)
        for r in rows:
            if float(r['estimated']) >= 0:
                plans[(r['run'], r['from'], r['to'])].append(r)
        for cell_rows in plans.values():
            observed = sum(int(r['success']) for r in cell_rows) / len(cell_rows)
            plan = sum(float(r['estimated']) for r in cell_rows) / len(cell_rows)
            pooled['cell_self'] += abs(float(cell_rows[0]['self_estimate']) - observed) * len(cell_rows)
            pooled['cell_plan'] += abs(plan - observed) * len(cell_rows)
            pooled['cell_n'] += len(cell_rows)
        print(f'{w} constant {const:.4f} | ' + ' | '.join(parts))
    if pooled['n']:
        print(f'{base}: pooled Brier ' + ', '.join(f'{k} {pooled[k] / pooled["n"]:.4f}' for k in names) +
              f'; mean cell |announced - observed| {pooled["cell_self"] / pooled["cell_n"]:.3f}, '
              f'|plans - observed| {pooled["cell_plan"] / pooled["cell_n"]:.3f}')
print('worlds meeting the pairwise bars: ' + ', '.join(f'{k} {worlds_ok[k]}' for k in names))

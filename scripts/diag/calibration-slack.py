#!/usr/bin/env python3
# Issue 13, twelfth round (a lead, not a fix): how practice's raw forecasts follow the time a
# rehearsal had. For the rehearsals that started on the previous goal (as heard) in the given
# `experiment calibration --worlds` outputs, prints the oracle success (diagnosis only) and the raw
# forecast per bin of slack = deadline − movement time, and the penalised logistic fit
# logit P(success) = a + b · logit(raw) + c · clamp(slack, ±0.3 s) / 0.1 s. With forecasts that
# used the time as they should, c would be near 0.
# Usage: python3 scripts/diag/calibration-slack.py OUT_DIR [OUT_DIR …]
import csv, glob, math, os, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_linalg import solve  # noqa: E402


def logistic(xs, ys, iterations=30, penalty=1e-3):
    k = len(xs[0])
    w = [0.0] * k
    for _ in range(iterations):
        g = [penalty * v for v in w]
        h = [[penalty * (i == j) for j in range(k)] for i in range(k)]
        for x, y in zip(xs, ys):
            p = 1 / (1 + math.exp(-sum(a * b for a, b in zip(x, w))))
            for i in range(k):
                g[i] += (p - y) * x[i]
                for j in range(k):
                    h[i][j] += p * (1 - p) * x[i] * x[j]
        w = [a - b for a, b in zip(w, solve(h, g))]
    return w


for base in sys.argv[1:]:
    rows = []
    for path in glob.glob(os.path.join(base, 'world-*', 'practice_forecasts.csv')):
        rows += [r for r in csv.DictReader(open(path)) if r['rehearsal'] == '1' and r['from_previous_goal'] == '1']
    raw = [min(max(float(r['estimated']), 1e-3), 1 - 1e-3) for r in rows]
    slack = [float(r['deadline_s']) - float(r['movement_time_s']) for r in rows]
    success = [int(r['oracle_played_goal']) for r in rows]
    xs = [[1.0, math.log(p / (1 - p)), max(-0.3, min(0.3, s)) / 0.1] for p, s in zip(raw, slack)]
    a, b, c = logistic(xs, success)
    print(f'{base}: {len(rows)} rehearsals; fit a {a:.2f}, b {b:.2f}, slack per 0.1 s {c:.2f}')
    edges = [-1, -0.15, -0.08, -0.03, 0.0, 0.05, 1]
    for lo, hi in zip(edges[:-1], edges[1:]):
        idx = [i for i, s in enumerate(slack) if lo <= s < hi]
        if idx:
            print(f'  slack [{lo:+.2f}, {hi:+.2f}) s: n {len(idx):4d} success {sum(success[i] for i in idx) / len(idx):.2f} '
                  f'raw {sum(raw[i] for i in idx) / len(idx):.2f}')

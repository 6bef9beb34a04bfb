#!/usr/bin/env python3
# Issue 13, thirteenth round (the diagnosis that found a bug): does the recalibration's Newton
# reach the MAP? For every (world, run, goal) of the given `experiment calibration --worlds` outputs,
# the per-goal fit of SuccessRecalibration::Fit (rehearsals, start and regime covariates, progress) by
# undamped Newton (the fit before the fix) and by Newton with step halving; prints the fits whose
# undamped end is above the MAP's objective, worst first.
# Usage: python3 scripts/diag/calibration-newton.py OUT_DIR [OUT_DIR …]
import csv, glob, math, os, sys, collections
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_linalg import solve
def logit(p):
    q = min(max(p, 1e-3), 1 - 1e-3); return math.log(q / (1 - q))
def obj(th, X, Y):
    v = 0.5 * (th[0] ** 2 + (th[1] - 1) ** 2 + sum(t * t for t in th[2:]))
    for x, y in zip(X, Y):
        z = sum(a * b for a, b in zip(th, x))
        v += (math.log1p(math.exp(-z)) if z > -30 else -z) if y else (math.log1p(math.exp(z)) if z < 30 else z)
    return v
def newton(X, Y, damped):
    th = [0, 1, 0, 0, 0]; mean = [0, 1, 0, 0, 0]
    for it in range(50):
        G = [a - m for a, m in zip(th, mean)]
        H = [[1.0 * (i == j) for j in range(5)] for i in range(5)]
        for x, y in zip(X, Y):
            z = sum(a * b for a, b in zip(th, x)); q = 1 / (1 + math.exp(-max(-700, min(700, z))))
            for i in range(5):
                G[i] += (q - y) * x[i]
                for j in range(5): H[i][j] += q * (1 - q) * x[i] * x[j]
        st = solve(H, G); lam = 1.0
        if damped:
            f0 = obj(th, X, Y)
            while obj([a - lam * b for a, b in zip(th, st)], X, Y) > f0 + 1e-12 and lam > 1e-6: lam /= 2
        th = [a - lam * b for a, b in zip(th, st)]
        if math.sqrt(sum(s * s for s in st)) * lam < 1e-10: return th, it + 1
    return th, 50
bad = tot = 0; worst = []
for base in sys.argv[1:]:
    for path in sorted(glob.glob(os.path.join(base, 'world-*', 'practice_forecasts.csv'))):
        byrun = collections.defaultdict(list)
        for r in csv.DictReader(open(path)): byrun[r['run']].append(r)
        for run, rs in byrun.items():
            N = len(rs)
            per = collections.defaultdict(lambda: ([], []))
            cnt = collections.Counter(r['goal'] for r in rs if r['rehearsal'] == '1')
            for i, r in enumerate(rs):
                g = r['goal']
                if cnt[g] >= 10 and r['rehearsal'] != '1': continue
                f = 1.0 if r['from_previous_goal'] == '1' else 0.0
                x = [1.0, logit(float(r['estimated'])), f, f if r['after_rehearsal'] == '1' else 0.0, (i + 1) / N - 1]
                per[g][0].append(x); per[g][1].append(1.0 if r['heard_goal'] == '1' else 0.0)
            for g, (X, Y) in per.items():
                u, iu = newton(X, Y, False); d, idd = newton(X, Y, True)
                tot += 1
                gap = obj(u, X, Y) - obj(d, X, Y)
                if gap > 1e-6:
                    bad += 1
                    worst.append((gap, '/'.join(path.split('/')[-3:-1]), run, g, iu, [round(v, 2) for v in u], [round(v, 2) for v in d]))
print(f'fits {tot}, undamped not at the MAP {bad}')
for w in sorted(worst, reverse=True)[:8]: print(w)

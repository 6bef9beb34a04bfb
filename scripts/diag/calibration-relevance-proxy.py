#!/usr/bin/env python3
# Issue 13, fourteenth round (offline proxy, before the candidate was built): per-goal
# recalibration as SuccessRecalibration::Fit fits it (damped Newton) against one whose forecasts are
# weighted by how near their command lies to imitation's median command for the goal (SIGMAS, m).
# It re-maps the per-attempt estimates of attempts.csv (raw = the inverse of the first map) and
# prints each world's and the pooled per-attempt Brier / ECE. Needs practice_forecasts.csv's
# command columns (written since that round).
# Usage: SIGMAS=0.005,0.01,0.02 python3 scripts/diag/calibration-relevance-proxy.py OUT_DIR [OUT_DIR …]
import csv, glob, math, os, sys, collections, statistics
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_linalg import solve
def logit(p):
    q = min(max(p, 1e-3), 1 - 1e-3); return math.log(q / (1 - q))
def fit(X, Y, W):
    th = [0, 1, 0, 0, 0]; mean = [0, 1, 0, 0, 0]
    def obj(t):
        v = 0.5 * sum((a - m) ** 2 for a, m in zip(t, mean))
        for x, y, w in zip(X, Y, W):
            z = sum(a * b for a, b in zip(t, x)); z = -z if y else z
            v += w * (z + math.log1p(math.exp(-z)) if z > 0 else w * math.log1p(math.exp(z)))
        return v
    f0 = obj(th)
    for it in range(60):
        G = [a - m for a, m in zip(th, mean)]
        H = [[1.0 * (i == j) for j in range(5)] for i in range(5)]
        for x, y, w in zip(X, Y, W):
            z = sum(a * b for a, b in zip(th, x)); q = 1 / (1 + math.exp(-max(-700, min(700, z))))
            for i in range(5):
                G[i] += w * (q - y) * x[i]
                for j in range(5): H[i][j] += w * q * (1 - q) * x[i] * x[j]
        st = solve(H, G); lam = 1.0
        while True:
            c = [a - lam * b for a, b in zip(th, st)]; f1 = obj(c)
            if f1 <= f0 or lam < 1e-8: break
            lam /= 2
        if f1 > f0: break
        th, f0 = c, f1
        if lam * math.sqrt(sum(s * s for s in st)) < 1e-10: break
    return th[0] + th[2] + th[3], th[1]
def score(P):
    # P: list of (p, y); Brier, ECE (10 bins)
    b = sum((p - y) ** 2 for p, y in P) / len(P)
    bins = collections.defaultdict(list)
    for p, y in P: bins[min(int(p * 10), 9)].append((p, y))
    ece = sum(abs(sum(p for p, _ in v) - sum(y for _, y in v)) for v in bins.values()) / len(P)
    return b, ece
sigmas = [float(s) for s in os.environ.get('SIGMAS', '0.005,0.01,0.02').split(',')]
agg = collections.defaultdict(list)
for base in sys.argv[1:]:
    for w in sorted(glob.glob(os.path.join(base, 'world-*'))):
        pf = list(csv.DictReader(open(os.path.join(w, 'practice_forecasts.csv'))))
        at = [r for r in csv.DictReader(open(os.path.join(w, 'attempts.csv'))) if r['body_model'] == '1']
        res = collections.defaultdict(list)
        for run in sorted({r['run'] for r in at}):
            rs = [r for r in pf if r['run'] == run]; N = len(rs)
            cnt = collections.Counter(r['goal'] for r in rs if r['rehearsal'] == '1')
            for g in sorted({r['to'] for r in at if r['run'] == run}):
                X, Y, C = [], [], []
                for i, r in enumerate(rs):
                    if r['goal'] != g or (cnt[g] >= 10 and r['rehearsal'] != '1'): continue
                    f = 1.0 if r['from_previous_goal'] == '1' else 0.0
                    X.append([1.0, logit(float(r['estimated'])), f, f if r['after_rehearsal'] == '1' else 0.0, (i + 1) / N - 1])
                    Y.append(1.0 if r['heard_goal'] == '1' else 0.0); C.append((float(r['command_x']), float(r['command_y'])))
                A = [r for r in at if r['run'] == run and r['to'] == g]
                a0, b0 = fit(X, Y, [1.0] * len(X)) if X else (0.0, 1.0)
                aim = (statistics.median(float(r['command_x']) for r in A), statistics.median(float(r['command_y']) for r in A))
                maps = {'M0': (a0, b0)}
                for s in sigmas:
                    W = [math.exp(-0.5 * ((c[0] - aim[0]) ** 2 + (c[1] - aim[1]) ** 2) / s ** 2) for c in C]
                    maps[f'near {s}'] = fit(X, Y, W) if X else (0.0, 1.0)
                for r in A:
                    raw = (logit(float(r['estimated'])) - a0) / b0
                    for k, (a, b) in maps.items(): res[k].append((1 / (1 + math.exp(-(a + b * raw))), float(r['success'])))
        line = [w.split('/')[-2] + '/' + w.split('/')[-1]]
        for k, P in res.items():
            br, ece = score(P); agg[k] += P; line.append(f'{k}: {br:.3f}/{ece:.3f}')
        print('  '.join(line))
print('pooled', '  '.join(f'{k}: {score(P)[0]:.4f}/{score(P)[1]:.4f}' for k, P in agg.items()))

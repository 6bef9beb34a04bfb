#!/usr/bin/env python3
# Issue 13, fourteenth round (diagnosis): which (run, pair) cells carry the calibration error? For
# every world of the given `experiment calibration --worlds` outputs, the attempts with the body
# model are grouped by (run, goal reached); a cell whose announcement (self_estimate) is more than
# 0.3 from its observed success is printed beside the rehearsals practice made of that goal from the
# previous goal (how often heard, their raw forecast, the same for the last third of them). The
# last line sums the attempt-weighted squared error of all cells and of those off by 0.3.
# Usage: python3 scripts/diag/calibration-cells-off.py OUT_DIR [OUT_DIR …]
import csv, sys, collections, glob, os
tot = collections.Counter()
for base in sys.argv[1:]:
    for w in sorted(glob.glob(os.path.join(base, 'world-*'))):
        c = collections.defaultdict(lambda: [0, 0, 0.0])
        for r in csv.DictReader(open(os.path.join(w, 'attempts.csv'))):
            if r['body_model'] != '1': continue
            v = c[(r['run'], int(r['to']))]; v[0] += 1; v[1] += int(r['success']); v[2] += float(r['self_estimate'])
        pf = list(csv.DictReader(open(os.path.join(w, 'practice_forecasts.csv'))))
        for (run, to), (n, s, e) in sorted(c.items()):
            err = e / n - s / n
            tot['cells'] += 1
            tot['sq'] += n * err * err
            tot['n'] += n
            if abs(err) > 0.3:
                reh = [r for r in pf if r['run'] == run and int(r['goal']) == to and r['rehearsal'] == '1' and r['from_previous_goal'] == '1']
                late = reh[-len(reh)//3:] if reh else []
                f = lambda x, k: sum(float(r[k]) for r in x) / max(1, len(x))
                tot['big'] += 1; tot['bign'] += n; tot['bigsq'] += n * err * err
                print(f'{w} run {run} ->{to}: n {n} obs {s/n:.2f} self {e/n:.2f} | rehearsals {len(reh)} heard {f(reh,"heard_goal"):.2f} raw {f(reh,"estimated"):.2f} last third heard {f(late,"heard_goal"):.2f} raw {f(late,"estimated"):.2f}')
print(dict(tot))

# Diagnosis (seen world sets only; issue 13, seventh round): where the pairwise announcements miss.
# A (run, pair) cell is "fast" when most of its attempts were commanded at the controller's least
# movement time (0.4 s: the time between onsets left no choice), "slow" otherwise. Per regime: the
# attempts' mean announced and observed success and the attempt-weighted mean |announced − observed|
# of the cells; then practice's rehearsals into the same goals that started on the previous goal
# (as heard), split by whether the reach before was a rehearsal too, their forecasts and what was
# heard, beside the attempts' success (needs practice_forecasts.csv's after_rehearsal column).
# Usage: python3 scripts/diag/calibration-regimes.py OUT_DIR... (dirs of `experiment calibration --worlds`)
import csv, json, statistics as st, sys
from collections import defaultdict

for base in sys.argv[1:]:
    s = json.load(open(base + '/summary.json'))
    cells = defaultdict(lambda: [0, 0.0, 0.0, 0.0])  # attempts, Σ announced, Σ observed, Σ |error|
    practice = defaultdict(lambda: defaultdict(lambda: [0.0, 0]))
    for wi, _ in enumerate(s['worlds']):
        wd = f'{base}/world-{wi + 1}'
        attempts = defaultdict(list)
        for r in csv.DictReader(open(wd + '/attempts.csv')):
            if r['body_model'] == '1':
                attempts[(int(r['run']), r['from'], int(r['to']))].append(r)
        rehearsals = defaultdict(list)
        for r in csv.DictReader(open(wd + '/practice_forecasts.csv')):
            if r['rehearsal'] == '1' and r['from_previous_goal'] == '1':
                rehearsals[(int(r['run']), int(r['goal']))].append(r)
        for (run, _, to), rows in attempts.items():
            regime = 'fast' if sum(r['movement_time_s'] == '0.4' for r in rows) > len(rows) / 2 else 'slow'
            observed = st.mean(int(r['success']) for r in rows)
            announced = float(rows[0]['self_estimate'])
            c = cells[regime]
            c[0] += len(rows); c[1] += announced * len(rows); c[2] += observed * len(rows)
            c[3] += abs(announced - observed) * len(rows)
            p = practice[regime]
            p['attempts'][0] += observed * len(rows); p['attempts'][1] += len(rows)
            for r in rehearsals.get((run, to), []):
                if 'after_rehearsal' not in r:
                    continue
                kind = 'after a rehearsal' if r['after_rehearsal'] == '1' else 'after a perturbed reach'
                p[kind + ', heard'][0] += int(r['heard_goal']); p[kind + ', heard'][1] += 1
                p[kind + ', forecast'][0] += float(r['estimated']); p[kind + ', forecast'][1] += 1
    for regime, c in sorted(cells.items()):
        print(f'{base} {regime}: {c[0]} attempts, announced {c[1] / c[0]:.3f}, observed {c[2] / c[0]:.3f}, '
              f'mean |announced - observed| {c[3] / c[0]:.3f}')
        print('   ' + '; '.join(f'{k} {v[0] / v[1]:.3f} ({v[1]})' for k, v in sorted(practice[regime].items()) if v[1]))

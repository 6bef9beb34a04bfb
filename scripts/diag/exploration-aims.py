#!/usr/bin/env python3
"""Summarises exploration-aims' AIMS=1 output (file given): the share of touches on another key than
the aim, the median miss, and the share of the way covered by the onset against the mean speed the
reach needed (issue 12, fourth round). Unimodal keyboard: 7 columns × 3 rows of 4 cm keys."""
import math, statistics as st, sys

rows = [list(map(float, l.split()[1:])) for l in open(sys.argv[1]) if l.startswith('   Q')]
rows = [r for r in rows if r[6] > 0]
key = lambda x, y: min(int(y / 0.04), 2) * 7 + min(int(x / 0.04), 6)
miss = [1000 * math.hypot(r[2] - r[4], r[3] - r[5]) for r in rows]
print(f'{len(rows)} reaches: touch on another key than the aim {sum(key(r[2], r[3]) != key(r[4], r[5]) for r in rows) / len(rows):.2f}, '
      f'median miss {st.median(miss):.1f} mm, over 40 mm {sum(m > 40 for m in miss) / len(miss):.2f}')
bins = {}
for sx, sy, ax, ay, tx, ty, t in rows:
    dx, dy = ax - sx, ay - sy
    length = math.hypot(dx, dy)
    if length < 0.01:
        continue
    f = ((tx - sx) * dx + (ty - sy) * dy) / length ** 2
    v = length / t
    b = next(i for i, hi in enumerate([0.1, 0.2, 0.4, 0.8, 1e9]) if v < hi)
    bins.setdefault(b, []).append(f)
for b, name in enumerate(['< 0.1', '0.1-0.2', '0.2-0.4', '0.4-0.8', '>= 0.8']):
    if b in bins:
        fs = bins[b]
        print(f'speed {name} m/s: {len(fs)} reaches, share of the way median {st.median(fs):.2f}, below 0.2: {sum(f < 0.2 for f in fs) / len(fs):.2f}')

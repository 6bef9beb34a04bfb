#!/usr/bin/env python3
# Issue 13, ninth round: how the with-body-model attempts whose command lies on the keyboard's edge
# (clamped there by the world) were forecast and how they went, against the others.
# Usage: python3 scripts/diag/calibration-edges.py OUT [OUT …]  (OUT: an `experiment calibration
# --worlds` directory). The built-in layouts are both 28 × 12 cm.
import csv, glob, sys

W, H = 0.28, 0.12
for d in sys.argv[1:]:
    n = edge = 0
    planned = {True: 0.0, False: 0.0}
    observed = {True: 0, False: 0}
    for f in sorted(glob.glob(d + '/world-*/attempts.csv')):
        for r in csv.DictReader(open(f)):
            if r['body_model'] != '1':
                continue
            n += 1
            x, y = float(r['command_x']), float(r['command_y'])
            on = x <= 1e-6 or y <= 1e-6 or x >= W - 1e-4 or y >= H - 1e-4
            edge += on
            planned[on] += float(r['estimated'])
            observed[on] += int(r['success'])
    rest = n - edge
    print(f"{d}: {n} attempts, command on the edge {edge} ({edge / n:.1%}): planned {planned[True] / max(edge, 1):.3f} "
          f"observed {observed[True] / max(edge, 1):.3f}; elsewhere planned {planned[False] / rest:.3f} "
          f"observed {observed[False] / rest:.3f}")

#!/usr/bin/env python3
# Issue 12 (measurement, no method change): how sure is one `experiment strategies` output of the
# prior/random median ratio of samples to the target precision? Per output: both medians, the
# summary's ratio and Mann-Whitney p, and a bootstrap 90 % interval of the ratio (2000 resamples of
# each strategy's runs, seeded) with the share of resamples at or under the bar's 0.8. A run that
# never reached the target counts as the sample budget + 1, so it sorts last, as the medians do.
# Usage: python3 scripts/diag/strategies-bootstrap.py OUT [OUT …]
import csv, json, os, random, statistics, sys

for d in sys.argv[1:]:
    s = json.load(open(os.path.join(d, 'summary.json')))
    budget = s['config'].get('samples', 200)
    runs = {'random': [], 'prior': []}
    for r in csv.DictReader(open(os.path.join(d, 'runs.csv'))):
        if r['strategy'] in runs:
            runs[r['strategy']].append(int(r['samples_to_target']) if r['reached_target'] == '1' else budget + 1)
    rng = random.Random(1)
    ratios = sorted(statistics.median(rng.choices(runs['prior'], k=len(runs['prior']))) /
                    statistics.median(rng.choices(runs['random'], k=len(runs['random']))) for _ in range(2000))
    t = s['tests']['prior_vs_random']
    print(f"{d}: prior {statistics.median(runs['prior'])} random {statistics.median(runs['random'])} "
          f"ratio {t['median_ratio']:.3f} p {t['p_value']:.2g} | bootstrap 90 % [{ratios[100]:.2f}, {ratios[1899]:.2f}], "
          f"P(ratio <= 0.8) {sum(x <= 0.8 for x in ratios) / len(ratios):.2f}")

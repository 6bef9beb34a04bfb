#!/usr/bin/env python3
# Issue 13, tenth round: how far are the per-world bars from what any forecaster could reach?
#
# For every world of an `experiment calibration --worlds` output, the attempts with the body model
# are grouped into cells (run, pair). Taking each cell's observed rate as its true chance, the
# attempts and the repetitions (rebuilt from attempts.csv as calibration-sequences.py does) are
# redrawn R times with the same counts, and a world "passes" a draw when the pairwise Brier is
# below the constant at the draw's observed rate and ≤ 0.20, the pairwise ECE (10 bins) ≤ 0.08
# and the whole-sequence Brier below its constant. Three forecasters are scored on the same draws:
#   perfect: announces each cell's true chance, and for a repetition the run's observed rate of
#            repetitions (the truth the repetitions are redrawn from: a repetition cut short because
#            a pair was not attempted fails, which a product of pair rates would miss);
#   pair:    announces each pair's rate over the world's runs (knows the world, not the run). Its
#            whole-sequence forecast is one constant for every run, which cannot score below the
#            constant at the observed rate: the sequence bar asks a forecaster to tell runs apart;
#   ours:    announces what the robot announced (`self_estimate`; for a repetition the product
#            of its pair announcements).
# The experiment's own sequence estimate also counts arrivals too late for the next note, so where
# many repetitions are cut short (a pair rarely attempted) "ours" here is only approximate; where
# none are, the two are close (dev set: the product's Brier within 0.001 of the experiment's in
# five worlds, 0.125 against 0.118 in world 4).
# The expected number of worlds passing is a less noisy figure than the count in one draw of
# outcomes; "perfect" is the ceiling the outcome noise leaves (a world observed at 1.00 cannot be
# beaten by any forecast under 1). The body-model bar is left out (it is not a forecast).
# With --cells, also the cells whose announcement is off by more than 0.2 (n ≥ 10) and the share
# of the attempt-weighted |announced − observed| they hold.
# Usage: python3 scripts/diag/calibration-ceiling.py [--draws R] [--cells] OUT [OUT …]
import argparse, collections, csv, glob, json, math, os, random, statistics, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_repetitions import repetitions  # noqa: E402


def score(p, y):
    brier = statistics.fmean((a - b) ** 2 for a, b in zip(p, y))
    rate = statistics.fmean(y)
    bins = collections.defaultdict(list)
    for a, b in zip(p, y):
        bins[min(int(a * 10), 9)].append((a, b))
    ece = sum(len(v) * abs(statistics.fmean(a for a, _ in v) - statistics.fmean(b for _, b in v))
              for v in bins.values()) / len(p)
    return brier, rate * (1 - rate), ece


def passes(cells, forecast, truth, reps, rng):
    p, y, sp, sy = [], [], [], []
    for k, n in cells.items():
        p += [forecast[k]] * n
        y += [1 if rng.random() < truth[k] else 0 for _ in range(n)]
    for run, (count, q) in reps.items():
        sp += [q if forecast is truth else math.prod(forecast[k] for k in forecast if k[0] == run)] * count
        sy += [1 if rng.random() < q else 0 for _ in range(count)]
    b, c, e = score(p, y)
    pairwise = b < c and b <= 0.2 and e <= 0.08
    ok = pairwise
    if sp:
        sb, sc, _ = score(sp, sy)
        ok = ok and sb < sc
    return ok, pairwise


def expected(cells, forecast, truth, reps, rng, draws):
    hits = [passes(cells, forecast, truth, reps, rng) for _ in range(draws)]
    return sum(a for a, _ in hits) / draws, sum(b for _, b in hits) / draws


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--draws', type=int, default=200)
    ap.add_argument('--cells', action='store_true')
    ap.add_argument('out', nargs='+')
    args = ap.parse_args()
    rng = random.Random(20261223)
    total = [0.0, 0.0, 0, 0.0]
    for out in args.out:
        perfect_sum = pair_sum = ours_sum = 0.0
        pw_sum = [0.0, 0.0, 0.0]
        per_world, big, weighted = [], 0.0, 0.0
        for path in sorted(glob.glob(out + '/world-*/attempts.csv'), key=lambda s: int(s.split('world-')[1].split('/')[0])):
            rows = [r for r in csv.DictReader(open(path)) if r['body_model'] == '1']
            by_cell = collections.defaultdict(list)
            announced = {}
            for r in rows:
                k = (r['run'], int(r['from']), int(r['to']))
                by_cell[k].append(int(r['success']))
                announced.setdefault(k, float(r['self_estimate']))
            cells = {k: len(v) for k, v in by_cell.items()}
            truth = {k: sum(v) / len(v) for k, v in by_cell.items()}
            reps = {}
            for run in sorted({r['run'] for r in rows}):
                rep = repetitions([(int(r['from']), int(r['to']), int(r['success'])) for r in rows if r['run'] == run])
                reps[run] = (len(rep), sum(rep) / len(rep) if rep else 0.0)
            perfect, perfect_pw = expected(cells, truth, truth, reps, rng, args.draws)
            pooled = collections.defaultdict(list)
            for k, v in by_cell.items():
                pooled[k[1:]] += v
            by_pair = {k: statistics.fmean(pooled[k[1:]]) for k in by_cell}
            pair, pair_pw = expected(cells, by_pair, truth, reps, rng, args.draws)
            ours, ours_pw = expected(cells, announced, truth, reps, rng, args.draws)
            pw_sum[0] += perfect_pw
            pw_sum[1] += pair_pw
            pw_sum[2] += ours_pw
            perfect_sum += perfect
            pair_sum += pair
            ours_sum += ours
            per_world.append(f'{perfect:.2f}/{pair:.2f}/{ours:.2f}')
            world = path.split('/')[-2]
            for k, v in sorted(by_cell.items()):
                err = len(v) * abs(announced[k] - truth[k])
                weighted += err
                if args.cells and abs(announced[k] - truth[k]) > 0.2 and len(v) >= 10:
                    big += err
                    times = collections.Counter(r['movement_time_s'] for r in rows
                                                if (r['run'], int(r['from']), int(r['to'])) == k).most_common(1)[0][0]
                    tau = statistics.fmean(float(r['time_available_s']) for r in rows
                                           if (r['run'], int(r['from']), int(r['to'])) == k)
                    print(f'  {world} run {k[0]} {k[1]}->{k[2]} n {len(v):3d} announced {announced[k]:.2f} '
                          f'observed {truth[k]:.2f} most common T {times} s, mean time available {tau:.2f} s')
        n = len(per_world)
        total[0] += perfect_sum
        total[1] += ours_sum
        total[2] += n
        total[3] += pair_sum
        print(f'{out}: expected worlds meeting the pairwise and sequence bars: perfect {perfect_sum:.2f}, '
              f'pair {pair_sum:.2f}, ours {ours_sum:.2f} of {n} (per world perfect/pair/ours: {" ".join(per_world)})')
        print(f'  the pairwise bars alone: perfect {pw_sum[0]:.2f}, pair {pw_sum[1]:.2f}, ours {pw_sum[2]:.2f}')
        if args.cells and weighted:
            print(f'  cells off by > 0.2 hold {big / weighted:.2f} of the attempt-weighted |announced - observed|')
    if len(args.out) > 1:
        print(f'all: perfect {total[0]:.2f}, pair {total[3]:.2f}, ours {total[1]:.2f} of {total[2]}')


main()

# Diagnosis: each world's pairwise ECE against the ECE perfectly calibrated announcements would show
# by binomial noise alone (200 simulations from the attempts' counts).
# Usage: python3 scripts/diag/calibration-floor.py OUT_DIR
import csv,random,sys,statistics as st
random.seed(1)
def ece(pairs):  # list of (p, outcome)
    bins=[[] for _ in range(10)]
    for p,o in pairs: bins[min(int(p*10),9)].append((p,o))
    n=len(pairs); return sum(len(b)*abs(st.mean(x for x,_ in b)-st.mean(y for _,y in b)) for b in bins if b)/n
base=sys.argv[1]
for w in range(1,7):
    att=[a for a in csv.DictReader(open(f'{base}/world-{w}/attempts.csv')) if a['body_model']=='1']
    obs=ece([(float(a['self_estimate']),int(a['success'])) for a in att])
    sims=[]
    for t in range(200):
        sims.append(ece([(float(a['self_estimate']), 1 if random.random()<float(a['self_estimate']) else 0) for a in att]))
    sims.sort()
    print(f'world {w}: observed pairwise ECE {obs:.3f}; if perfectly calibrated: median {st.median(sims):.3f}, 90% {sims[180]:.3f}, P(>0.08) {sum(s>0.08 for s in sims)/200:.2f}')

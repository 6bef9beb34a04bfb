# Diagnosis (seen world sets only; issue 13, seventh round): per (run, pair) cell, how far the pairwise
# announcement and the attempts' own plans (mean estimated success) were from the observed success,
# attempt-weighted over the set. Usage: python3 scripts/diag/calibration-plans.py OUT_DIR...
import csv,sys,json,statistics as st
from collections import defaultdict
for base in sys.argv[1:]:
  s=json.load(open(base+'/summary.json')); n=0; es=ep=0.0
  for wi,_ in enumerate(s['worlds']):
    C=defaultdict(list)
    for r in csv.DictReader(open(f'{base}/world-{wi+1}/attempts.csv')):
        if r['body_model']=='1' and float(r['estimated'])>=0: C[(r['run'],r['from'],r['to'])].append(r)
    for R in C.values():
        obs=st.mean(int(r['success']) for r in R); se=float(R[0]['self_estimate']); pl=st.mean(float(r['estimated']) for r in R)
        n+=len(R); es+=abs(se-obs)*len(R); ep+=abs(pl-obs)*len(R)
  print(base, 'mean cell |self-obs| %.3f  |plan-obs| %.3f'%(es/n, ep/n))

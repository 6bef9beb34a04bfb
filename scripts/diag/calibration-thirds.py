# Diagnosis: a cell's rehearsal forecasts vs what was heard, per third of practice.
# Usage: python3 scripts/diag/calibration-thirds.py OUT_DIR WORLD RUN GOAL
import csv,sys,statistics as st
base,w,run,g=sys.argv[1],int(sys.argv[2]),sys.argv[3],int(sys.argv[4])
pf=[r for r in csv.DictReader(open(f'{base}/world-{w}/practice_forecasts.csv')) if r['run']==run and int(r['goal'])==g and r['rehearsal']=='1']
n=len(pf); out=[]
for q in range(3):
    p=pf[q*n//3:(q+1)*n//3]
    out.append('%.2f/%.2f(%d)'%(st.mean(float(r['estimated']) for r in p),st.mean(int(r['heard_goal']) for r in p),len(p)))
print(base,w,run,g,' '.join(out))

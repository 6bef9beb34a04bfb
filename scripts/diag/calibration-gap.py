# Diagnosis: per world and pair, announced vs planned vs achieved, and the rehearsals into the goal.
# Usage: python3 scripts/diag/calibration-gap.py OUT_DIR
import csv,sys,collections
# per world/pair: imitation (body model) announced vs succeeded; rehearsals from previous goal into that goal: forecast vs heard
base=sys.argv[1]
for w in range(1,7):
    att=list(csv.DictReader(open(f'{base}/world-{w}/attempts.csv')))
    pf=list(csv.DictReader(open(f'{base}/world-{w}/practice_forecasts.csv')))
    goals=sorted({int(a['to']) for a in att})
    line=[]
    for g in goals:
        A=[a for a in att if a['body_model']=='1' and int(a['to'])==g]
        R=[r for r in pf if int(r['goal'])==g and r['rehearsal']=='1' and r['from_previous_goal']=='1']
        ann=sum(float(a['self_estimate']) for a in A)/max(1,len(A)); suc=sum(int(a['success']) for a in A)/max(1,len(A))
        est=sum(float(a['estimated']) for a in A)/max(1,len(A))
        re=sum(float(r['estimated']) for r in R)/max(1,len(R)); rh=sum(int(r['heard_goal']) for r in R)/max(1,len(R))
        line.append(f"g{g}: ann {ann:.2f} est {est:.2f} succ {suc:.2f}({len(A)}) | reh {re:.2f}/{rh:.2f}({len(R)})")
    print(f"world {w}:\n  "+"\n  ".join(line))

# Diagnosis (seen world sets only): refits the practice recalibration from practice_forecasts.csv as
# lab::SuccessRecalibration does (by-start), inverts it on attempts.csv, and scores alternatives.
# Usage: python3 scripts/diag/calibration-recal.py OUT_DIR... (dirs of `experiment calibration --worlds`)
# Offline: refit the practice recalibration as the code does, invert it on the attempts' estimates,
# and score alternatives (per-goal map = what ran, pooled map, partial pooling, none).
import csv,sys,math,os,statistics as st
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_linalg import solve

class V(list):
    def __matmul__(s,o): return sum(a*b for a,b in zip(s,o))
def logit(p): q=min(max(p,1e-3),1-1e-3); return math.log(q/(1-q))
def sig(z): return 1/(1+math.exp(-max(min(z,700),-700)))
def fit(X,y,prior_mean,prior_prec):
    th=list(prior_mean)
    for _ in range(50):
        g=[prior_prec*(th[i]-prior_mean[i]) for i in range(3)]; H=[[prior_prec if i==j else 0.0 for j in range(3)] for i in range(3)]
        for x,t in zip(X,y):
            q=sig(sum(a*b for a,b in zip(th,x)))
            for i in range(3):
                g[i]+=(q-t)*x[i]
                for j in range(3): H[i][j]+=q*(1-q)*x[i]*x[j]
        step=solve(H,g); th=[th[i]-step[i] for i in range(3)]
        if math.sqrt(sum(v*v for v in step))<1e-10: break
    return th
def ece(P,Y):
    bins=[[] for _ in range(10)]
    for p,y in zip(P,Y): bins[min(int(p*10),9)].append((p,y))
    return sum(len(b)*abs(st.mean(x for x,_ in b)-st.mean(t for _,t in b)) for b in bins if b)/len(P)
def brier(P,Y): return st.mean((p-y)**2 for p,y in zip(P,Y))
methods=['per-goal','pooled','partial','none']
tot={m:([],[]) for m in methods}
for base in sys.argv[1:]:
  for w in range(1,7):
    att=[a for a in csv.DictReader(open(f'{base}/world-{w}/attempts.csv')) if a['body_model']=='1']
    pf=list(csv.DictReader(open(f'{base}/world-{w}/practice_forecasts.csv')))
    res={m:([],[]) for m in methods}
    for run in sorted({a['run'] for a in att}):
        F=[r for r in pf if r['run']==run]
        goals=sorted({int(r['goal']) for r in F}|{int(a['to']) for a in att if a['run']==run})
        def data(rows):
            X=[([1.0,logit(float(r['estimated'])),1.0 if r['from_previous_goal']=='1' else 0.0]) for r in rows]
            return X,[int(r['heard_goal']) for r in rows]
        I=1.0; m0=[0.0,1.0,0.0]
        R_all=[r for r in F if r['rehearsal']=='1']
        pooled=fit(*data(R_all),m0,I) if R_all else m0
        maps={}
        for g in goals:
            Fg=[r for r in F if int(r['goal'])==g]; Rg=[r for r in Fg if r['rehearsal']=='1']
            rows=Rg if len(Rg)>=10 else Fg
            th=fit(*data(rows),m0,I) if rows else m0
            thp=fit(*data(Rg),pooled,I*4.0) if Rg else pooled   # per-goal deviations, prior s.d. 0.5 around the pooled map
            maps[g]=(th,thp)
        for a in att:
            if a['run']!=run: continue
            g=int(a['to']); th,thp=maps[g]; A=th[0]+th[2]; B=th[1]
            est=float(a['estimated']); raw=sig((logit(est)-A)/B)
            y=int(a['success'])
            preds={'per-goal':est,'pooled':sig(pooled[0]+pooled[2]+pooled[1]*logit(raw)),
                   'partial':sig(thp[0]+thp[2]+thp[1]*logit(raw)),'none':raw}
            for m in methods: res[m][0].append(preds[m]); res[m][1].append(y); tot[m][0].append(preds[m]); tot[m][1].append(y)
    print(base.split('/')[-1],w,'  '.join(f"{m}: B {brier(*res[m]):.3f} ece {ece(*res[m]):.3f}" for m in methods))
print('ALL','  '.join(f"{m}: B {brier(*tot[m]):.3f} ece {ece(*tot[m]):.3f}" for m in methods))

# Diagnosis (seen world sets only; issue 13, seventh round): refits the by-regime recalibration per
# (run, goal) from practice_forecasts.csv as lab::SuccessRecalibration::Fit does, optionally with a
# progress covariate (reach index / N − 1, applied at 0: the end of practice; PAR = its prior precision)
# or recency weights (2^(−age / (PAR·N))), and maps the pairwise announcements through (inverse of the
# map that ran, then the new one) — approximate: an announcement is a mean over draws of mapped plans.
# Usage: python3 scripts/diag/calibration-screen.py none|progress|recency PAR OUT_DIR...
import csv,sys,math,os,statistics as st
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from calibration_linalg import solve
import json
def logit(p): q=min(max(p,1e-6),1-1e-6); return math.log(q/(1-q))
def sig(z): return 1/(1+math.exp(-max(min(z,700),-700)))
def fit(F,g,mode,par):
    N=len(F)
    ch=[i for i,r in enumerate(F) if int(r['goal'])==g and r['rehearsal']=='1']
    idx=ch if len(ch)>=10 else [i for i,r in enumerate(F) if int(r['goal'])==g]
    K=5
    th=[0.,1.,0.,0.,0.]; m=list(th)
    prec=[1,1,1,1,par if mode=='progress' else 1]
    for _ in range(60):
        G=[prec[i]*(th[i]-m[i]) for i in range(K)]; H=[[prec[i] if i==j else 0.0 for j in range(K)] for i in range(K)]
        for i in idx:
            r=F[i]; f=1.0 if r['from_previous_goal']=='1' else 0.0
            x=[1.0,logit(float(r['estimated'])),f,f*(1.0 if r['after_rehearsal']=='1' else 0.0),(i/N-1.0) if mode=='progress' else 0.0]
            w=2**(-(N-1-i)/(par*N)) if mode=='recency' else 1.0
            q=sig(sum(a*b for a,b in zip(th,x))); y=1.0 if r['heard_goal']=='1' else 0.0
            for a in range(K):
                G[a]+=w*(q-y)*x[a]
                for b in range(K): H[a][b]+=w*q*(1-q)*x[a]*x[b]
        s=solve(H,G); th=[t-d for t,d in zip(th,s)]
        if math.sqrt(sum(d*d for d in s))<1e-10: break
    return th[0]+th[2]+th[3],th[1]
def score(P,Y):
    b=st.mean((p-y)**2 for p,y in zip(P,Y)); r=st.mean(Y); c=r*(1-r)
    bins=[[] for _ in range(10)]
    for p,y in zip(P,Y): bins[min(int(p*10),9)].append((p,y))
    e=sum(len(B)*abs(st.mean(x for x,_ in B)-st.mean(t for _,t in B)) for B in bins if B)/len(P)
    return b,c,e
mode=sys.argv[1]; par=float(sys.argv[2])
for base in sys.argv[3:]:
  s=json.load(open(base+'/summary.json')); AP=[];AY=[];A0=[]; npass0=npass=0
  for wi,w in enumerate(s['worlds']):
    wd=f'{base}/world-{wi+1}'
    att=[a for a in csv.DictReader(open(wd+'/attempts.csv')) if a['body_model']=='1']
    pf=list(csv.DictReader(open(wd+'/practice_forecasts.csv')))
    P0=[];P=[];Y=[]
    for run in sorted({a['run'] for a in att}):
        F=[r for r in pf if r['run']==run]; maps={}
        for a in att:
            if a['run']!=run: continue
            g=int(a['to'])-1+1
            if g not in maps: maps[g]=(fit(F,g,'none',1),fit(F,g,mode,par))
            (a0,b0),(a1,b1)=maps[g]
            se=float(a['self_estimate']); raw=sig((logit(se)-a0)/b0); new=sig(a1+b1*logit(raw))
            P0.append(se);P.append(new);Y.append(int(a['success']))
    b0,c,e0=score(P0,Y); b1,_,e1=score(P,Y); AP+=P;AY+=Y;A0+=P0
    npass0+= b0<c and b0<=0.2 and e0<=0.08; npass+= b1<c and b1<=0.2 and e1<=0.08
    print(f'  w{wi+1} brier {b0:.3f}->{b1:.3f} const {c:.3f} ece {e0:.3f}->{e1:.3f}')
  print(base, mode, par, 'pairwise bars (brier<const, <=0.2, ece<=0.08) %d -> %d'%(npass0,npass), 'pooled ece %.3f -> %.3f'%(score(A0,AY)[2],score(AP,AY)[2]))

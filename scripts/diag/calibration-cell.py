# Diagnosis: one (world, run, goal) cell: practice forecasts by kind against imitation's attempts.
# Usage: python3 scripts/diag/calibration-cell.py OUT_DIR WORLD RUN GOAL (goals numbered from 1)
import csv,sys,math,statistics as st
import os; exec(open(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'calibration-recal.py')).read().split("methods=")[0])
base,w,run,g=sys.argv[1],int(sys.argv[2]),sys.argv[3],int(sys.argv[4])
att=[a for a in csv.DictReader(open(f'{base}/world-{w}/attempts.csv')) if a['body_model']=='1' and a['run']==run and int(a['to'])==g]
pf=[r for r in csv.DictReader(open(f'{base}/world-{w}/practice_forecasts.csv')) if r['run']==run and int(r['goal'])==g]
R=[r for r in pf if r['rehearsal']=='1']; Rp=[r for r in R if r['from_previous_goal']=='1']
def m(rows,k): return st.mean(float(r[k]) for r in rows) if rows else float('nan')
print('forecasts',len(pf),'rehearsals',len(R),'from prev',len(Rp))
for name,rows in [('all',pf),('reh',R),('reh-prev',Rp),('reh-other',[r for r in R if r['from_previous_goal']=='0']),('perturbed',[r for r in pf if r['rehearsal']=='0'])]:
    print(f'  {name:10s} n {len(rows):3d} raw {m(rows,"estimated"):.2f} heard {m(rows,"heard_goal"):.2f}'+(f' oracle {m(rows,"oracle_played_goal"):.2f}' if rows and 'oracle_played_goal' in rows[0] else ''))
X=[(1.0,logit(float(r['estimated'])),1.0 if r['from_previous_goal']=='1' else 0.0) for r in (R if len(R)>=10 else pf)]
th=fit(X,[int(r['heard_goal']) for r in (R if len(R)>=10 else pf)],[0.0,1.0,0.0],1.0)
A=th[0]+th[2];B=th[1]
raws=[sig((logit(float(a['estimated']))-A)/B) for a in att]
print('map a+c %.2f b %.2f (a %.2f c %.2f)'%(A,B,th[0],th[2]),' attempts n',len(att),'raw %.2f est %.2f succ %.2f'%(st.mean(raws),m(att,'estimated'),m(att,'success')))
print('  attempts T %.2f tau %.2f'%(m(att,'movement_time_s'),m(att,'time_available_s')))

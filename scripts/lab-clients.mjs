// Teaching clients against a running lab server, and the latency of GET /api/v1/health meanwhile
// (issue 14: health p99 ≤ 50 ms while 8 clients demonstrate and explore on long-note layouts).
//
// Each client does what an instructor's browser does: creates a real-time session on a layout of
// long keys (10 s, 5 s, 2.5 s), demonstrates (202: the session's worker renders and perceives it),
// waits for the demonstration, explores, and every 250 ms reads the session, the evaluation, the
// curves and its goals' samples of p(X|S=g), as the teaching page does; then stops and waits
// until the session is idle. A probe reads GET /api/v1/health at 50/s, open loop, over one
// keep-alive connection, from the first client's start to the last client's end, each request
// timed from its write to the end of its response. Prints one line of figures and exits 1 if a
// request failed or a client did not get through.
//
// Usage: node scripts/lab-clients.mjs BASE_URL [CLIENTS=8] [ROUNDS=40] [SAMPLES=50]
//   e.g. node scripts/lab-clients.mjs http://127.0.0.1:18601
import http from 'node:http';

const [base, clientsArg = '8', roundsArg = '40', samplesArg = '50'] = process.argv.slice(2);
if (!base) {
  console.error('usage: node scripts/lab-clients.mjs BASE_URL [CLIENTS] [ROUNDS] [SAMPLES]');
  process.exit(2);
}
const kClients = Number(clientsArg);
const kRounds = Number(roundsArg);
const kSamples = Number(samplesArg);
const kProbeRate = 50;
const kLayout = {
  name: 'long', columns: ['C', 'D', 'E', 'F', 'G', 'A', 'B'], durations: [10, 5, 2.5],
  column_width_m: 0.04, row_height_m: 0.04,
};
const kSequences = ['C:10 D:5', 'E:5 F:2.5 G:10'];
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function request(agent, method, path, { token, body } = {}) {
  return new Promise((resolve) => {
    const headers = { accept: 'application/json' };
    if (token) headers.authorization = `Bearer ${token}`;
    if (method !== 'GET') headers['content-type'] = 'application/json';
    const data = body === undefined ? undefined : JSON.stringify(body);
    const req = http.request(`${base}${path}`, { method, agent, headers }, (res) => {
      const chunks = [];
      res.on('data', (c) => chunks.push(c));
      res.on('end', () => {
        const text = Buffer.concat(chunks).toString();
        let json = null;
        try { json = text ? JSON.parse(text) : null; } catch { json = null; }
        resolve({ status: res.statusCode, json, text });
      });
    });
    req.on('error', (e) => resolve({ status: 0, json: null, text: e.message }));
    req.setTimeout(120000, () => req.destroy(new Error('timeout')));
    if (data !== undefined) req.write(data);
    req.end();
  });
}

const problems = [];
function expect(ok, what) {
  if (!ok) problems.push(what);
  return ok;
}

async function waitNoJob(agent, id, token, timeoutMs) {
  const deadline = Date.now() + timeoutMs;
  while (Date.now() < deadline) {
    const s = await request(agent, 'GET', `/api/v1/sessions/${id}`, { token });
    if (s.status === 200 && s.json.job === null) return s.json;
    await sleep(50);
  }
  return null;
}

const phases = { demonstrate_ms: [], explored_samples: [] };
async function client(i) {
  const agent = new http.Agent({ keepAlive: true, maxSockets: 1 });
  try {
    const created = await request(agent, 'POST', '/api/v1/sessions',
                                  { body: { layout: kLayout, seed: 11 + i, realtime: true } });
    if (!expect(created.status === 201, `client ${i}: create ${created.status} ${created.text}`)) return false;
    const { id, token } = created.json;
    const s = `/api/v1/sessions/${id}`;
    const t0 = performance.now();
    const posted = await request(agent, 'POST', `${s}/demonstration`, { token, body: { sequence: kSequences[i % 2] } });
    if (!expect(posted.status === 202, `client ${i}: demonstration ${posted.status} ${posted.text}`)) return false;
    const heard = await waitNoJob(agent, id, token, 120000);
    phases.demonstrate_ms.push(performance.now() - t0);
    if (!expect(heard && heard.phase === 'demonstrated', `client ${i}: demonstration ended ${JSON.stringify(heard?.last_job)}`)) return false;
    const goals = heard.goals.length;
    const explore = await request(agent, 'POST', `${s}/explore`, { token, body: { samples: kSamples } });
    if (!expect(explore.status === 202, `client ${i}: explore ${explore.status} ${explore.text}`)) return false;
    for (let k = 0; k < kRounds; ++k) {
      const reads = [
        request(agent, 'GET', s, { token }),
        request(agent, 'GET', `${s}/evaluation`, { token }),
        request(agent, 'GET', `${s}/curves`, { token }),
      ];
      for (let g = 0; g < goals; ++g) reads.push(request(agent, 'GET', `${s}/model/instrument/samples?goal=${g}&n=300`, { token }));
      for (const r of await Promise.all(reads)) {
        expect([200, 202].includes(r.status), `client ${i}: read ${r.status} ${r.text.slice(0, 200)}`);
      }
      await sleep(250);
    }
    await request(agent, 'POST', `${s}/stop`, { token });
    const idle = await waitNoJob(agent, id, token, 30000);
    if (!expect(idle !== null, `client ${i}: still busy 30 s after stop`)) return false;
    phases.explored_samples.push(idle.counts.instrument_samples);
    const del = await request(agent, 'DELETE', s, { token });
    expect([202, 204].includes(del.status), `client ${i}: delete ${del.status} ${del.text}`);
    return true;
  } finally {
    agent.destroy();
  }
}

let probing = true;
const latencies = [];
let probeErrors = 0;
async function probe() {
  const agent = new http.Agent({ keepAlive: true, maxSockets: 1 });
  const period = 1000 / kProbeRate;
  const t0 = performance.now();
  for (let i = 0; probing; ++i) {
    const wait = t0 + i * period - performance.now();
    if (wait > 0) await sleep(wait);
    const start = performance.now();
    const r = await request(agent, 'GET', '/api/v1/health');
    latencies.push(performance.now() - start);
    if (r.status !== 200) ++probeErrors;
  }
  agent.destroy();
}

const probing_done = probe();
const results = await Promise.all(Array.from({ length: kClients }, (_, i) => client(i)));
probing = false;
await probing_done;
latencies.sort((a, b) => a - b);
const q = (p) => latencies[Math.min(latencies.length - 1, Math.floor(p * latencies.length))].toFixed(1);
const mean = (v) => (v.length ? v.reduce((a, b) => a + b, 0) / v.length : 0);
console.log(`health while ${kClients} clients demonstrate and explore (long notes): n ${latencies.length}, ` +
            `p50 ${q(0.5)} ms, p99 ${q(0.99)} ms, max ${latencies[latencies.length - 1].toFixed(1)} ms, ` +
            `${probeErrors} errors; clients through ${results.filter(Boolean).length}/${kClients}, ` +
            `demonstration ${(mean(phases.demonstrate_ms) / 1000).toFixed(1)} s (mean), ` +
            `samples explored ${mean(phases.explored_samples).toFixed(1)} (mean)`);
for (const p of problems.slice(0, 20)) console.log(`problem: ${p}`);
process.exit(problems.length || probeErrors ? 1 : 0);

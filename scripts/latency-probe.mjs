// Latency probe: GET URL at a fixed rate over one keep-alive connection for a while, each
// request timed from when it is written to when its response has arrived (what wrk times), then
// prints one line: "probe N reads at R/s: p50 .. p90 .. p99 .. max .. ms, E errors". At a low rate
// the server is never kept waiting by the probe; a probe that starts late (its CPU is busy with the
// load generator) does not count its own delay.
// Usage: node scripts/latency-probe.mjs URL [SECONDS=8] [RATE=200] [HEADER: VALUE]...
import http from 'node:http';

const [url, seconds = '8', rate = '200', ...headerArgs] = process.argv.slice(2);
if (!url) {
  console.error('usage: node scripts/latency-probe.mjs URL [SECONDS] [RATE] [HEADER: VALUE]...');
  process.exit(2);
}
const headers = {};
for (const h of headerArgs) {
  const colon = h.indexOf(':');
  if (colon < 1) { console.error(`latency-probe: bad header '${h}'`); process.exit(2); }
  headers[h.slice(0, colon).trim()] = h.slice(colon + 1).trim();
}
const agent = new http.Agent({ keepAlive: true, maxSockets: 1 });
const periodMs = 1000 / Number(rate);
const total = Math.max(1, Math.round(Number(seconds) * Number(rate)));
const latencies = [];
let errors = 0;

function once() {
  return new Promise((resolve) => {
    const req = http.get(url, { agent, headers }, (res) => {
      res.resume();
      res.on('end', () => resolve(res.statusCode === 200));
    });
    req.on('error', () => resolve(false));
  });
}

const t0 = performance.now();
for (let i = 0; i < total; ++i) {
  const due = t0 + i * periodMs;
  const wait = due - performance.now();
  if (wait > 0) await new Promise((r) => setTimeout(r, wait));
  const start = performance.now();
  const ok = await once();
  if (!ok) ++errors;
  latencies.push(performance.now() - start);
}
agent.destroy();
latencies.sort((a, b) => a - b);
const q = (p) => latencies[Math.min(latencies.length - 1, Math.floor(p * latencies.length))].toFixed(2);
console.log(`probe ${latencies.length} reads at ${rate}/s: p50 ${q(0.5)} ms, p90 ${q(0.9)} ms, p99 ${q(0.99)} ms, ` +
            `max ${latencies[latencies.length - 1].toFixed(2)} ms, ${errors} errors`);
process.exit(errors ? 1 : 0);

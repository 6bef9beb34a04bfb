#!/usr/bin/env node
// End-to-end test of the browser lab in Debian's chromium (playwright-core), against a real
// `notereach serve` (NOTEREACH_BINARY or --binary PATH) or, with --mock, tests/web/mock-server.mjs.
//   node tests/web/e2e.mjs --binary build/release/server/notereach [--update-docs] [--keep]
// Flow: create a session, key in a sequence, demonstrate and play it, explore 20 samples, see the
// scatter, curves and self-evaluation fill, learn the body model, imitate, kill and restart the
// server and see the page reconnect, open the observer link (controls disabled; a POST with the
// observer token is refused with 403), run an experiment. Fails on any console error (except the
// connection errors while the server is down) and on any request to a host other than 127.0.0.1.
// Screenshots go to tests/web/artifacts/ and, with --update-docs, to docs/screenshots/.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import net from 'node:net';
import { fileURLToPath } from 'node:url';
import { createRequire } from 'node:module';
import * as issue15 from './e2e-issue15.mjs';
import * as issue13 from './e2e-issue13.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const repo = path.resolve(here, '../..');
const require = createRequire(path.join(repo, 'web/package.json'));
const { chromium } = require('playwright-core');

const argv = process.argv.slice(2);
const flag = (f) => argv.includes(f);
const opt = (f) => (argv.includes(f) ? argv[argv.indexOf(f) + 1] : undefined);
const mock = flag('--mock');
const binary = opt('--binary') ?? process.env.NOTEREACH_BINARY;
const updateDocs = flag('--update-docs');
const webDir = path.resolve(opt('--web') ?? path.join(repo, 'web/dist'));
const artifacts = path.join(here, 'artifacts');
const docsShots = path.join(repo, 'docs/screenshots');
const kStepTimeoutMs = Number(process.env.E2E_STEP_TIMEOUT_MS ?? 60000);

if (!mock && !binary) {
  console.error('e2e: give the server binary (--binary PATH or NOTEREACH_BINARY) or --mock');
  process.exit(2);
}
if (!fs.existsSync(path.join(webDir, 'index.html'))) {
  console.error(`e2e: ${webDir}/index.html missing: run scripts/build-web.sh first`);
  process.exit(2);
}
fs.mkdirSync(artifacts, { recursive: true });
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'notereach-e2e-'));
const dbPath = path.join(tmp, mock ? 'db.json' : 'db.sqlite');

function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
    s.on('error', reject);
  });
}

let server = null;
let serverLog = null;
function startServer(port) {
  const args = ['serve', '--port', String(port), '--bind', '127.0.0.1', '--db', dbPath, '--web', webDir];
  const [cmd, full] = mock ? [process.execPath, [path.join(here, 'mock-server.mjs'), ...args]] : [path.resolve(binary), args];
  serverLog = fs.openSync(path.join(artifacts, 'server.log'), 'a');
  server = spawn(cmd, full, { stdio: ['ignore', serverLog, serverLog] });
  server.on('exit', (code, sig) => { if (server && !server.expectedExit) console.error(`e2e: server exited (${code ?? sig})`); });
  return waitHealth(port);
}
async function waitHealth(port, timeoutMs = 30000) {
  const t0 = Date.now();
  while (Date.now() - t0 < timeoutMs) {
    try {
      const r = await fetch(`http://127.0.0.1:${port}/api/v1/health`);
      if (r.ok) return r.json();
    } catch { /* not up yet */ }
    await new Promise((r) => setTimeout(r, 150));
  }
  throw new Error(`server did not answer /api/v1/health on port ${port} within ${timeoutMs} ms (see ${artifacts}/server.log)`);
}
function killServer(signal = 'SIGKILL') {
  return new Promise((resolve) => {
    if (!server || server.exitCode !== null) return resolve();
    server.expectedExit = true;
    server.once('exit', () => resolve());
    server.kill(signal);
  });
}

// ---- checks ----
let passed = 0;
let failed = 0;
// A failed step is reported and the flow goes on (so one run shows every failure), unless the
// step is `fatal` (later steps need what it makes).
async function step(name, fn, { fatal = false } = {}) {
  const t0 = Date.now();
  try {
    await fn();
    ++passed;
    console.log(`ok - ${name} (${Date.now() - t0} ms)`);
  } catch (e) {
    ++failed;
    console.log(`not ok - ${name}: ${e.message.split('\n')[0]}`);
    if (fatal) throw e;
  }
}
function assert(cond, message) {
  if (!cond) throw new Error(message);
}

const consoleErrors = [];
const foreignRequests = [];
const wsUrls = [];
let serverDown = false;
const kDownNoise = /ERR_CONNECTION_REFUSED|ERR_CONNECTION_RESET|ERR_EMPTY_RESPONSE|WebSocket connection to .* failed|Failed to fetch|net::ERR_/;
function guard(page, label) {
  page.on('console', (msg) => {
    if (msg.type() !== 'error') return;
    const text = msg.text();
    if (serverDown && kDownNoise.test(text)) return;
    consoleErrors.push(`${label}: ${text}`);
  });
  page.on('pageerror', (err) => consoleErrors.push(`${label}: uncaught ${err.message}`));
  const check = (url) => {
    const u = new URL(url);
    if (u.protocol === 'data:' || u.protocol === 'blob:' || u.protocol === 'about:') return;
    if (u.hostname !== '127.0.0.1') foreignRequests.push(`${label}: ${url}`);
  };
  page.on('request', (req) => check(req.url()));
  page.on('websocket', (ws) => { wsUrls.push(ws.url()); check(ws.url()); });
}
async function shot(pageOrLocator, name) {
  const file = path.join(artifacts, `${name}.png`);
  await pageOrLocator.screenshot({ path: file });
  if (updateDocs) {
    fs.mkdirSync(docsShots, { recursive: true });
    fs.copyFileSync(file, path.join(docsShots, `${name}.png`));
  }
}
const state = (page) => page.evaluate(() => {
  const s = window.notereach.state;
  return { samples: s.instrumentSamples, job: s.job, phase: s.phase, role: s.role, connection: s.connection, trials: s.trials.length, body: s.bodyErrors.length, curves: s.curves.points.length, evaluation: s.evaluation };
});
async function until(page, what, pred, timeoutMs = kStepTimeoutMs) {
  const t0 = Date.now();
  let last;
  while (Date.now() - t0 < timeoutMs) {
    last = await state(page);
    if (pred(last)) return last;
    await page.waitForTimeout(150);
  }
  throw new Error(`timed out waiting for ${what}; last state ${JSON.stringify(last).slice(0, 300)}`);
}

// The server may send a job's last progress message before its session reads idle; wait for
// GET /sessions/{id} to say job null before starting the next job (else 409 Conflict).
async function serverIdle(page, timeoutMs = 20000) {
  const { session, token } = Object.fromEntries(new URLSearchParams(new URL(page.url()).hash.slice(1)));
  const t0 = Date.now();
  while (Date.now() - t0 < timeoutMs) {
    const r = await fetch(`${new URL(page.url()).origin}/api/v1/sessions/${session}`, { headers: { authorization: `Bearer ${token}` } });
    if (r.ok && (await r.json()).job === null) return;
    await new Promise((res) => setTimeout(res, 100));
  }
  throw new Error('the session stayed busy');
}

// ---- the flow ----
const port = await freePort();
const base = `http://127.0.0.1:${port}`;
let browser = null;
let exitCode = 0;
try {
  const health = await startServer(port);
  console.log(`# server ${mock ? 'mock' : binary} ${health.version} on ${base}, db ${dbPath}`);
  browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--autoplay-policy=no-user-gesture-required', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'],
  });
  const context = await browser.newContext({ viewport: { width: 1366, height: 768 } });
  const page = await context.newPage();
  guard(page, 'instructor');
  page.setDefaultTimeout(kStepTimeoutMs);
  // what the issue-15 steps (tests/web/e2e-issue15.mjs) use of this flow
  const t = {
    page, context, base, step, assert, until, serverIdle, state, shot, guard, mock, wsUrls, artifacts,
    teachingUrl: () => page.url(),
    async restart() {
      serverDown = true;
      await killServer('SIGKILL');
      await startServer(port);
      await until(page, 'the stream again', (s) => s.connection === 'open', 30000);
      serverDown = false;
    },
  };

  await step('teaching page loads from the server', async () => {
    await page.goto(`${base}/`);
    await page.getByRole('button', { name: 'Create session' }).waitFor();
  }, { fatal: true });
  await issue15.beforeSession(t);

  await step('create a session (fast, simulated time)', async () => {
    await page.locator('#seed').fill('7');
    await page.locator('#fast').check();
    await page.getByRole('button', { name: 'Create session' }).click();
    await page.locator('#session-info').waitFor({ state: 'visible' });
    await until(page, 'a live stream', (s) => s.connection === 'open' && s.role === 'instructor');
    const hash = new URL(page.url()).hash;
    assert(/session=.+&token=.+/.test(hash), `URL hash keeps the session: ${hash}`);
    await page.waitForFunction(() => document.querySelectorAll('.kbd .key').length === 21, null, { timeout: 10000 })
      .catch(() => { throw new Error('the unimodal keyboard has 21 keys'); });
  }, { fatal: true });
  await issue15.afterCreate(t);

  await step('type a sequence by clicking keys', async () => {
    await page.getByRole('button', { name: 'Clear' }).click();
    for (const [note, d] of [['C', 0.5], ['F', 0.5], ['D', 0.5], ['E', 1]]) {
      await page.getByRole('button', { name: `key ${note}, ${d} s`, exact: true }).click();
    }
    const v = await page.locator('#sequence').inputValue();
    assert(v === 'C:0.5 F:0.5 D:0.5 E:1', `sequence from keys: '${v}'`);
    // keyboard only: focus a key, press Enter, then Backspace the note away in the text field
    await page.getByRole('button', { name: 'key G, 2 s', exact: true }).focus();
    await page.keyboard.press('Enter');
    const v2 = await page.locator('#sequence').inputValue();
    assert(v2 === 'C:0.5 F:0.5 D:0.5 E:1 G:2', `sequence after Enter on a key: '${v2}'`);
    await page.locator('#sequence').fill(v);
  });

  await step('a bad sequence is explained before it is sent', async () => {
    await page.locator('#sequence').fill('C:0.5 H:1');
    const msg = await page.locator('#seq-msg').textContent();
    assert(msg.includes("unknown note 'H'"), `message: ${msg}`);
    await page.locator('#sequence').fill('C:0.5 F:0.5 D:0.5 E:1');
  });

  await step('demonstrate and list the perceived goals', async () => {
    await page.getByRole('button', { name: 'Demonstrate' }).click();
    await page.locator('#goals li').nth(3).waitFor();
    assert(await page.locator('#goals li').count() === 4, 'four goals');
    await until(page, 'phase demonstrated', (s) => s.phase === 'demonstrated');
  }, { fatal: true });

  await step('play what the robot heard (Web Audio)', async () => {
    await page.getByRole('button', { name: /Play what the robot heard/ }).click();
    await page.locator('#play[data-played]').waitFor({ state: 'attached' });
    const secs = Number(await page.locator('#play').getAttribute('data-played'));
    assert(secs > 2 && secs < 10, `the WAV lasts ${secs} s`);
  });

  await step('explore 20 samples: candidates, scatter, curves, self-evaluation', async () => {
    await page.locator('#samples').fill('20');
    await page.locator('#budget').fill('50');
    await page.locator('#strategy').selectOption('posterior');
    await page.getByRole('button', { name: 'Start' }).click();
    await until(page, 'the exploration job', (s) => s.job !== null || s.samples > 0, 20000);
    await shot(page.locator('#kbd').locator('..'), 'keyboard');
    await until(page, '20 samples and the job finished', (s) => s.samples >= 20 && s.job === null);
    await page.waitForFunction(() => [...document.querySelectorAll('#scatter svg.mini')].every((s) => Number(s.dataset.samples) > 0) && document.querySelectorAll('#scatter svg.mini').length === 4);
    const dots = await page.locator('#scatter circle.dot').count();
    assert(dots >= 4 * 100, `scatter has ${dots} dots`);
    await page.waitForFunction(() => Number(document.querySelector('#curves').dataset.points) > 1);
    const refreshes = await page.locator('#scatter svg.mini').first().getAttribute('data-refreshes');
    assert(Number(refreshes) >= 1, `scatter refreshed ${refreshes} times`);
    await page.waitForFunction(() => document.querySelectorAll('#eval tbody tr').length === 4 && !document.querySelector('#eval tbody td.muted'));
    const evalText = await page.locator('#eval tbody').innerText();
    assert(/likely/.test(evalText), `self-evaluation text: ${evalText.slice(0, 200)}`);
    assert((await page.locator('#eval-seq').innerText()).startsWith('Whole sequence'), 'whole-sequence verdict');
  });
  await issue15.afterExplore(t);

  await step('learn the body model (30 reaches)', async () => {
    await serverIdle(page);
    await page.locator('#reaches').fill('30');
    await page.getByRole('button', { name: 'Learn body model' }).click();
    await until(page, '30 body samples', (s) => s.body >= 30 && s.job === null);
    await page.waitForFunction(() => document.querySelectorAll('#body-hist rect').length > 0);
  });

  await step('imitate 2 repetitions: notes light up, success per pair', async () => {
    await serverIdle(page);
    await page.locator('#repetitions').fill('2');
    await page.getByRole('button', { name: 'Imitate' }).click();
    // Every note played lights up as it is heard; after only 20 samples the robot may never find
    // itself on a goal it knows, and then says so instead of counting attempts.
    await page.waitForFunction(() => document.querySelector('#heard').textContent.includes('imitating'));
    await serverIdle(page, 120000);
    await page.waitForFunction(() => document.querySelectorAll('#pairs tbody tr').length > 0 ||
                                     document.body.textContent.includes('explore more first'));
  });
  await issue15.afterImitate(t);

  await step('screenshots of every view (laptop 1366×768)', async () => {
    await page.waitForTimeout(300);
    await shot(page, 'teaching');
    await shot(page.locator('#scatter').locator('..'), 'model-scatter');
    await shot(page.locator('#curves').locator('..'), 'curves');
    await shot(page.locator('#body-hist').locator('..'), 'body-model');
    await shot(page.locator('#eval').locator('..'), 'self-evaluation');
    await shot(page.locator('#pairs').locator('..'), 'imitate');
    await shot(page.locator('#three').locator('..'), 'explore-3d');
    await page.screenshot({ path: path.join(artifacts, 'teaching-full.png'), fullPage: true });
    if (updateDocs) fs.copyFileSync(path.join(artifacts, 'teaching-full.png'), path.join(docsShots, 'teaching-full.png'));
  });

  const before = await state(page);
  await step('kill and restart the server: the page says so and resynchronises', async () => {
    serverDown = true;
    await killServer('SIGKILL');
    await page.locator('#banner', { hasText: 'reconnecting' }).waitFor({ timeout: 20000 });
    await shot(page.locator('#banner'), 'reconnecting');
    await startServer(port);
    await page.locator('#banner', { hasText: 'Reconnected' }).waitFor({ timeout: 30000 });
    serverDown = false;
    const after = await until(page, 'resync', (s) => s.connection === 'open' && s.samples >= before.samples && s.trials >= before.trials);
    assert(after.samples === before.samples, `samples after restart ${after.samples} vs ${before.samples}`);
    await shot(page, 'reconnected');
  }, { fatal: true });
  await issue15.afterReconnect(t);
  await issue15.interrupted(t);
  await issue15.unknownSession(t);
  await issue15.replay(t);

  await step('observer link: same view, controls disabled, POST refused with 403', async () => {
    const link = await page.locator('#observer-link').inputValue();
    assert(link.startsWith(base) && link.includes('token='), `observer link: ${link}`);
    const obs = await context.newPage();
    guard(obs, 'observer');
    await obs.goto(link);
    await until(obs, 'observer role', (s) => s.role === 'observer' && s.connection === 'open');
    await obs.locator('#goals li').nth(3).waitFor();
    const enabled = await obs.locator('.ctl:enabled, .kbd .key:enabled').count();
    assert(enabled === 0, `${enabled} controls enabled for the observer`);
    assert((await obs.locator('#role').innerText()).includes('observer'), 'observer badge');
    const { session, token } = Object.fromEntries(new URLSearchParams(new URL(link).hash.slice(1)));
    const r = await fetch(`${base}/api/v1/sessions/${session}/explore`, { method: 'POST', headers: { authorization: `Bearer ${token}`, 'content-type': 'application/json' }, body: JSON.stringify({ strategy: 'random', samples: 1, budget_ms: 10 }) });
    assert(r.status === 403, `observer POST explore → ${r.status}`);
    assert((r.headers.get('content-type') ?? '').includes('problem+json'), 'a problem+json reply');
    await shot(obs, 'observer');
    await obs.close();
  });

  await step('projector layout (1920×1080)', async () => {
    await page.setViewportSize({ width: 1920, height: 1080 });
    await page.waitForTimeout(400);
    await shot(page, 'teaching-1920');
    await page.setViewportSize({ width: 1366, height: 768 });
  });

  await step('experiments page: run, progress, report, downloads, past runs', async () => {
    const ex = await context.newPage();
    guard(ex, 'experiments');
    await ex.goto(`${base}/experiments.html`);
    await ex.locator('#name').selectOption('strategies');
    await ex.locator('#runs').fill('1');
    await ex.locator('#samples').fill('10');
    await ex.locator('#budget').fill('5');
    await ex.locator('#jobs').fill('1');
    await ex.getByRole('button', { name: 'Start' }).click();
    await ex.locator('#exp-text', { hasText: /running|queued|done/ }).waitFor();
    await ex.locator('#report:not([hidden])').waitFor({ timeout: Math.max(kStepTimeoutMs, 180000) });
    const csv = await ex.locator('#dl-csv').getAttribute('href');
    const r = await fetch(`${base}${csv}`);
    assert(r.ok && (r.headers.get('content-type') ?? '').includes('csv'), `results.csv → ${r.status}`);
    assert(await ex.locator('#runs-table tbody tr').count() >= 1, 'past runs listed');
    await ex.waitForTimeout(500);
    await ex.screenshot({ path: path.join(artifacts, 'experiments.png'), fullPage: true });
    if (updateDocs) fs.copyFileSync(path.join(artifacts, 'experiments.png'), path.join(docsShots, 'experiments.png'));
    await ex.close();
  });

  const experimentId = await issue15.experiments(t);
  await issue15.compare(t, experimentId);
  await issue13.ablations(t);
  await issue15.darkTheme(t);

  await step('no console errors and no request to another host', async () => {
    assert(foreignRequests.length === 0, `requests to other hosts: ${foreignRequests.join(', ')}`);
    assert(consoleErrors.length === 0, `console errors: ${consoleErrors.join(' | ')}`);
  });
} catch (e) {
  exitCode = 1;
  console.error(`e2e: ${e.stack ?? e}`);
  if (consoleErrors.length) console.error(`console errors so far: ${consoleErrors.join(' | ')}`);
} finally {
  if (browser) await browser.close();
  await killServer('SIGTERM');
  if (!flag('--keep')) fs.rmSync(tmp, { recursive: true, force: true });
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(exitCode || (failed ? 1 : 0));

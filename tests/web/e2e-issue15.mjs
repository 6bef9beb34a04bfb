// End-to-end steps of issue 15 (the browser lab as instructors and researchers expect it), run by
// tests/web/e2e.mjs at their places in its flow. Each group gets the flow's helpers in `t`:
// {page, context, base, step, assert, until, serverIdle, shot, guard, restart, mock, consoleErrors}.
import fs from 'node:fs';

const sessionOf = (page) => Object.fromEntries(new URLSearchParams(new URL(page.url()).hash.slice(1)));

/** Before any session: hints instead of blank panels, Copy disabled, the limits published. */
export async function beforeSession(t) {
  const { page, step, assert } = t;
  await t.step('before a session: keyboard and 3-D panels say what will appear; Copy is disabled', async () => {
    assert(await page.locator('#kbd-empty').isVisible(), 'a hint where the keyboard will be');
    assert(await page.locator('#three-empty').isVisible(), 'a hint where the 3-D view will be');
    assert(await page.locator('#copy-link').isDisabled(), 'Copy disabled without a link');
  });
}

/** Right after the session is created: its settings, one Tab stop for the keys, the stream's auth. */
export async function afterCreate(t) {
  const { page, step, assert } = t;
  await step('the session shows its own settings (from GET /sessions/{id})', async () => {
    await page.locator('#settings dd[data-setting="seed"]').waitFor();
    const seed = await page.locator('#settings dd[data-setting="seed"]').innerText();
    const time = await page.locator('#settings dd[data-setting="time"]').innerText();
    const layout = await page.locator('#settings dd[data-setting="layout"]').innerText();
    assert(seed === '7' && /simulated/.test(time) && layout === 'unimodal', `settings: seed ${seed}, time ${time}, layout ${layout}`);
    // the 64-bit world seed digit for digit (a JS number would round it)
    const { session, token } = sessionOf(page);
    const raw = await (await fetch(`${t.base}/api/v1/sessions/${session}`, { headers: { authorization: `Bearer ${token}` } })).text();
    const want = /"world_seed":\s*(\d+)/.exec(raw)?.[1];
    const shown = await page.locator('#settings dd[data-setting="world seed"]').innerText();
    assert(shown === want, `world seed shown ${shown}, server ${want}`);
  });
  await step('a note no key plays and a demonstration over the limit are refused inline, in the server\'s words', async () => {
    const limits = await (await fetch(`${t.base}/api/v1/limits`)).json();
    const seq = page.locator('#sequence');
    await seq.fill(Array.from({ length: 500 }, () => 'C:0.5').join(' '));
    await page.locator('#seq-msg', { hasText: `at most ${limits.sessions.demonstration.max_notes} notes` }).waitFor({ timeout: 5000 });
    await seq.fill('C:0.5 C:0.7');
    await page.locator('#seq-msg', { hasText: "no key of layout 'unimodal' plays C:0.7" }).waitFor({ timeout: 5000 });
    await seq.fill('C#:1');
    await page.locator('#seq-msg', { hasText: "no key of layout 'unimodal' plays C#:1" }).waitFor({ timeout: 5000 });
    await seq.fill([...Array.from({ length: 15 }, () => 'C:2'), 'C:1', 'C:0.5'].join(' '));
    await page.locator('#seq-msg', { hasText: 'the demonstration lasts 31.5 s; at most 30 s' }).waitFor({ timeout: 5000 });
    // the server says the same
    const { session, token } = sessionOf(page);
    const r = await fetch(`${t.base}/api/v1/sessions/${session}/demonstration`, { method: 'POST', headers: { authorization: `Bearer ${token}`, 'content-type': 'application/json' }, body: JSON.stringify({ sequence: 'C:0.5 C:0.7' }) });
    const detail = (await r.json()).detail;
    assert(r.status === 400 && detail === "no key of layout 'unimodal' plays C:0.7", `server: ${r.status} ${detail}`);
    await seq.fill('C:0.5 F:0.5 D:0.5 E:1');
  });
  await step('keys: one Tab stop, arrow keys move the focus, Enter adds the note', async () => {
    await page.locator('#sequence').fill('');
    const stops = await page.locator('.kbd .key[tabindex="0"]').count();
    assert(stops === 1, `${stops} keys in the Tab order`);
    await page.locator('.kbd .key[tabindex="0"]').focus();
    const first = await page.evaluate(() => document.activeElement.getAttribute('aria-label'));
    await page.keyboard.press('ArrowRight');
    const second = await page.evaluate(() => document.activeElement.getAttribute('aria-label'));
    assert(first !== second && /^key /.test(second), `ArrowRight: ${first} → ${second}`);
    await page.keyboard.press('ArrowUp');
    const third = await page.evaluate(() => document.activeElement.getAttribute('aria-label'));
    assert(/, 1 s$/.test(third), `ArrowUp from a 0.5 s key reaches the 1 s row: ${third}`);
    await page.keyboard.press('Enter');
    const v = await page.locator('#sequence').inputValue();
    assert(v === third.replace(/^key (\S+), (\S+) s$/, '$1:$2'), `Enter added '${v}' for ${third}`);
    await page.keyboard.press('Tab');
    const out = await page.evaluate(() => document.activeElement.classList.contains('key'));
    assert(!out, 'Tab leaves the keyboard at once');
    await page.locator('#sequence').fill('C:0.5 F:0.5 D:0.5 E:1');
  });
  await step('the stream authenticates by its first message: no token in any WebSocket URL', async () => {
    assert(t.wsUrls.length > 0, 'a WebSocket was opened');
    const bad = t.wsUrls.filter((u) => /token=/i.test(u));
    assert(bad.length === 0, `token in WebSocket URLs: ${bad.join(', ')}`);
  });
}

/** After the exploration: field limits, text alternatives, zoom/pan, orbit. */
export async function afterExplore(t) {
  const { page, step, assert } = t;
  await step('explore fields are checked against the limits before sending', async () => {
    await page.locator('#samples').fill('100000');
    await page.locator('#explore-msg', { hasText: 'samples: must be an integer in [1, 5000], got 100000' }).waitFor({ timeout: 5000 });
    await page.locator('#samples').fill('20');
    assert((await page.locator('#explore-msg').innerText()) === '', 'message cleared');
  });
  await step('small ones: a number once per pair, no "note 101" while exploring, "–" for unknown', async () => {
    const said = await page.locator('#eval tbody tr td:nth-child(4)').allInnerTexts();
    assert(said.every((x) => !/^(un)?likely \(\d/.test(x)), `the sentence repeats the number: ${said.join(' | ')}`);
    const est = await page.locator('#eval tbody tr td:nth-child(2)').allInnerTexts();
    assert(est.every((x) => /^(\d+ %|< 1 %|–)$/.test(x)), `estimates: ${est.join(', ')}`);
    const heard = await page.locator('#heard').innerText();
    assert(!/exploring note \d+/.test(heard), `heard line: ${heard}`);
  });
  await step('text alternatives: curves as a table and a summary, scatter and 3-D labelled with their data', async () => {
    const label = await page.locator('#curves').getAttribute('aria-label');
    assert(/learning curves over \d+ samples: real precision/.test(label), `curves label: ${label}`);
    assert(await page.locator('#curves-table tbody tr').count() > 0, 'a hidden table of the curves');
    const cell = await page.locator('#scatter svg.mini').first().getAttribute('aria-label');
    assert(/^\d+ samples of p\(X\|S=goal 1\)/.test(cell), `scatter label: ${cell}`);
    const three = await page.locator('#three').getAttribute('aria-label');
    assert(/3-D view of the .*keyboard \(21 keys\)/.test(three), `3-D label: ${three}`);
    assert(await page.locator('#goal-precision tbody tr').count() === 4, 'per-goal precision');
  });
  await step('scatter: wheel zooms, drag pans, reset restores', async () => {
    const svg = page.locator('#scatter svg.mini').first();
    await svg.scrollIntoViewIfNeeded();
    const box = await svg.boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.wheel(0, -300);
    await page.waitForTimeout(100);
    const zoom = Number(await page.locator('#scatter').getAttribute('data-zoom'));
    assert(zoom > 1.2, `zoomed in ×${zoom}`);
    const vb0 = await svg.getAttribute('viewBox');
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 40, box.y + box.height / 2 + 10, { steps: 4 });
    await page.mouse.up();
    const vb1 = await svg.getAttribute('viewBox');
    assert(vb0 !== vb1, `pan moved the view: ${vb0} → ${vb1}`);
    const other = await page.locator('#scatter svg.mini').nth(1).getAttribute('viewBox');
    assert(other === vb1, 'every goal follows the zoom');
    await t.shot(page.locator('#scatter').locator('..'), 'scatter-zoomed');
    await page.locator('#scatter-reset').click();
    assert(Number(await page.locator('#scatter').getAttribute('data-zoom')) === 1, 'reset');
  });
  await step('3-D view: drag orbits the camera, reset puts it back', async () => {
    const canvas = page.locator('#three canvas');
    if (!(await canvas.count())) return; // no WebGL in this browser: the view says so
    await canvas.scrollIntoViewIfNeeded();
    const before = await page.evaluate(() => window.notereach.camera());
    const box = await canvas.boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 80, box.y + box.height / 2 - 20, { steps: 6 });
    await page.mouse.up();
    const after = await page.evaluate(() => window.notereach.camera());
    assert(Math.hypot(after[0] - before[0], after[1] - before[1], after[2] - before[2]) > 0.01, `camera ${before} → ${after}`);
    await t.shot(page.locator('#three').locator('..'), 'explore-3d-orbit');
    await page.locator('#three-reset').click();
    const reset = await page.evaluate(() => window.notereach.camera());
    assert(Math.hypot(reset[0] - before[0], reset[1] - before[1], reset[2] - before[2]) < 1e-6, 'reset');
  });
}

/** After imitation: the robot's own playing, and the CSV exports. */
export async function afterImitate(t) {
  const { page, step, assert } = t;
  await step('play what the robot played (GET …/trials.wav)', async () => {
    if (!(await page.locator('#play-played').isEnabled())) {
      const n = await page.evaluate(() => window.notereach.state.trials.length);
      assert(n === 0, `${n} trials but the button is disabled`);
      return;
    }
    await page.locator('#play-played').click();
    await page.locator('#play-played[data-played]').waitFor({ state: 'attached', timeout: 30000 });
    const secs = Number(await page.locator('#play-played').getAttribute('data-played'));
    assert(secs > 0, `the robot's playing lasts ${secs} s`);
  });
  await step('per-sample CSV downloads: samples, trials, curves (built from REST)', async () => {
    const { session, token } = sessionOf(page);
    for (const kind of ['samples', 'trials', 'curves']) {
      const [dl] = await Promise.all([page.waitForEvent('download'), page.locator(`#csv-${kind}`).click()]);
      const file = await dl.path();
      const text = fs.readFileSync(file, 'utf8');
      const lines = text.trim().split('\n');
      assert(dl.suggestedFilename() === `${session}-${kind}.csv`, `file name ${dl.suggestedFilename()}`);
      const header = lines[0].split(',');
      const want = { samples: 'seq', trials: 'seq', curves: 'sample' }[kind];
      assert(header[0] === want, `${kind}.csv header: ${lines[0]}`);
      const r = await fetch(`${t.base}/api/v1/sessions/${session}`, { headers: { authorization: `Bearer ${token}` } });
      const counts = (await r.json()).counts;
      if (kind === 'samples') assert(lines.length - 1 === counts.instrument_samples, `${lines.length - 1} rows vs ${counts.instrument_samples} samples`);
      if (kind === 'trials') assert(lines.length - 1 === counts.trials, `${lines.length - 1} rows vs ${counts.trials} trials`);
      fs.copyFileSync(file, `${t.artifacts}/${kind}.csv`);
    }
  });
}

/** After the reconnect: every panel restored from REST (a fresh load too). */
export async function afterReconnect(t) {
  const { page, step, assert } = t;
  await step('reload: per-goal table, the sequence message and the settings come back from REST', async () => {
    await page.reload();
    await t.until(page, 'live again', (s) => s.connection === 'open');
    await page.waitForFunction(() => document.querySelectorAll('#goal-precision tbody tr').length === 4, null, { timeout: 30000 });
    const msg = await page.locator('#seq-msg').innerText();
    assert(msg === '4 notes, 2.5 s', `message under the sequence: ${msg}`);
    assert((await page.locator('#sequence').inputValue()) === 'C:0.5 F:0.5 D:0.5 E:1', 'the session\'s sequence');
    assert((await page.locator('#settings dd[data-setting="seed"]').innerText()) === '7', 'the session\'s seed, not the form\'s');
  });
}

/** A job cut short by a restart: "interrupted at 22/300 — resume". */
export async function interrupted(t) {
  const { page, step, assert } = t;
  await step('a restart during exploration: "interrupted at N/300", resume posts the rest', async () => {
    await t.serverIdle(page);
    await page.locator('#samples').fill('300');
    await page.locator('#decide').selectOption('candidates');
    await page.locator('#budget').fill('10');
    await page.getByRole('button', { name: 'Start' }).click();
    const s0 = (await t.state(page)).samples;
    await t.until(page, 'a few samples', (s) => s.job !== null && s.samples >= s0 + 3 && s.job.done >= 3, 60000);
    await t.restart();
    await page.locator('#job-text', { hasText: /interrupted at \d+\/300/ }).waitFor({ timeout: 30000 });
    const text = await page.locator('#job-text').innerText();
    const done = Number(/at (\d+)\/300/.exec(text)[1]);
    await page.locator('#resume').waitFor({ state: 'visible' });
    await t.shot(page.locator('#job-text').locator('..').locator('..'), 'interrupted');
    const posted = page.waitForRequest((r) => r.method() === 'POST' && r.url().endsWith('/explore'));
    await page.locator('#resume').click();
    const body = JSON.parse((await posted).postData());
    assert(body.samples === 300 - done && body.candidates === 10, `resume posted ${JSON.stringify(body)} after ${done}`);
    await t.until(page, 'the resumed job', (s) => s.job !== null, 20000);
    await page.getByRole('button', { name: 'Stop' }).click();
    await t.serverIdle(page, 30000);
    await t.until(page, 'idle again', (s) => s.job === null, 20000);
  });
}

/** An unknown session: one clear message, no retrying, the id gone from the URL. */
export async function unknownSession(t) {
  const { step, assert } = t;
  await step('an unknown session: clear message, no retries, id removed from the URL', async () => {
    const p = await t.context.newPage();
    const errors = [];
    p.on('console', (m) => { if (m.type() === 'error' && !/status of 40[14]/.test(m.text())) errors.push(m.text()); });
    p.on('pageerror', (e) => errors.push(e.message));
    let asks = 0;
    p.on('request', (r) => { if (r.url().includes('/sessions/ffffffffffffffff')) ++asks; });
    await p.goto(`${t.base}/#session=ffffffffffffffff&token=not-a-token`);
    await p.locator('#errors', { hasText: 'cannot be opened' }).waitFor({ timeout: 10000 });
    const n = asks;
    await p.waitForTimeout(3000);
    assert(asks === n, `asked again: ${n} → ${asks}`);
    assert(!new URL(p.url()).hash.includes('ffff'), `URL keeps the id: ${p.url()}`);
    assert(errors.length === 0, `console: ${errors.join(' | ')}`);
    await t.shot(p.locator('#errors'), 'unknown-session');
    await p.close();
  });
  await step('a session deleted while open: the page stops retrying within a few attempts', async () => {
    const r = await (await fetch(`${t.base}/api/v1/sessions`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ realtime: false }) })).json();
    const p = await t.context.newPage();
    const errors = [];
    p.on('console', (m) => { if (m.type() === 'error' && !/status of 40[14]|WebSocket connection to .* failed/.test(m.text())) errors.push(m.text()); });
    await p.goto(`${t.base}/#session=${r.id}&token=${r.token}`);
    await t.until(p, 'live', (s) => s.connection === 'open');
    const del = await fetch(`${t.base}/api/v1/sessions/${r.id}`, { method: 'DELETE', headers: { authorization: `Bearer ${r.token}` } });
    assert(del.status === 204, `DELETE → ${del.status}`);
    await p.locator('#errors', { hasText: 'cannot be opened' }).waitFor({ timeout: 20000 });
    assert(!new URL(p.url()).hash.includes(r.id), 'the id is gone from the URL');
    assert(errors.length === 0, `console: ${errors.join(' | ')}`);
    await p.close();
  });
}

/** The replay page at its own URL. */
export async function replay(t) {
  const { page, step, assert } = t;
  await step('replay: timeline over samples and trials, step, play, candidates, the robot heard', async () => {
    const link = await page.locator('#replay-link').getAttribute('href');
    const p = await t.context.newPage();
    t.guard(p, 'replay');
    await p.goto(new URL(link, page.url()).href);
    await p.waitForFunction(() => Number(document.body.dataset.loaded) > 0, null, { timeout: 30000 });
    const { session, token } = sessionOf(page);
    const auth = { headers: { authorization: `Bearer ${token}` } };
    const counts = (await (await fetch(`${t.base}/api/v1/sessions/${session}`, auth)).json()).counts;
    const max = Number(await p.locator('#rp-range').getAttribute('max'));
    assert(max + 1 === counts.instrument_samples + counts.trials, `timeline ${max + 1} vs ${counts.instrument_samples} + ${counts.trials}`);
    await p.locator('#rp-range').fill('5');
    assert((await p.locator('#rp-entry').innerText()).startsWith('sample'), 'a sample at position 5');
    const first = (await (await fetch(`${t.base}/api/v1/sessions/${session}/samples?cursor=0&limit=10`, auth)).json()).samples;
    const stored = first[5]?.candidates?.length ?? 0;
    const drawn = Number(await p.locator('#rp-kbd').getAttribute('data-candidates'));
    assert(drawn === stored, `candidates drawn ${drawn}, stored ${stored}`);
    assert(await p.locator('#rp-kbd circle.tip').count() === 1, 'the fingertip');
    // The arm at that touch: the stored links (base to fingertip), drawn solid; dashed before.
    const links = first[5]?.links?.length ?? 0;
    const arm = p.locator('#rp-kbd polyline.arm-links');
    assert(await arm.count() === 1, 'the arm is drawn');
    assert(Number(await arm.getAttribute('data-links')) === (links || 2), `arm of ${links} stored links`);
    assert((await arm.getAttribute('class')).includes('assumed') === (links === 0), 'solid when stored');
    const dots = await p.locator('#rp-dots circle').count();
    assert(dots === 6, `${dots} samples drawn at position 5`);
    await p.getByRole('button', { name: 'step forward' }).click();
    assert(await p.locator('#rp-dots circle').count() === 7, 'step forward adds one sample');
    await p.waitForFunction(() => /at=6/.test(location.hash));
    await p.getByRole('button', { name: 'play', exact: true }).click();
    await p.waitForTimeout(800);
    await p.getByRole('button', { name: 'pause', exact: true }).click();
    const at = await p.evaluate(() => window.notereachReplay.position);
    assert(at > 6, `play moved to ${at}`);
    await t.shot(p, 'replay');
    if (counts.trials > 0) {
      await p.locator('#rp-range').fill(String(max));
      assert((await p.locator('#rp-entry').innerText()).startsWith('trial'), 'the last step is a trial');
      await p.locator('#rp-hear').click();
      await p.locator('#rp-hear[data-played]').waitFor({ state: 'attached', timeout: 30000 });
    }
    // the link reopens the same step
    await p.goto(new URL(link.replace(/&at=\d+|$/, '&at=3'), page.url()).href);
    await p.reload();
    await p.waitForFunction(() => Number(document.body.dataset.loaded) > 0);
    assert(await p.evaluate(() => window.notereachReplay.position) === 3, 'at=3 reopens step 4');
    await p.close();
  });
}

/** The experiments page: limits, goals against the layout, budget words, figures, URL, files. */
export async function experiments(t) {
  const { step, assert } = t;
  const ex = await t.context.newPage();
  t.guard(ex, 'experiments-15');
  const posts = [];
  ex.on('request', (r) => { if (r.method() === 'POST' && r.url().endsWith('/api/v1/experiments')) posts.push(JSON.parse(r.postData())); });
  await ex.goto(`${t.base}/experiments.html`);
  await step('experiments: menu labels name the report\'s figures (strategies Fig. 6)', async () => {
    const labels = await ex.locator('#name option').allInnerTexts();
    assert(labels[0].includes('(Fig. 6)'), `strategies: ${labels[0]}`);
    assert(!labels.some((l) => l.includes('Fig. 10')), 'no Fig. 10');
  });
  await step('experiments: goals the layout does not play and fields over the limits are refused inline', async () => {
    await ex.locator('#goals').fill('C:0.7');
    await ex.locator('#goals-msg', { hasText: "goals: no key of layout 'unimodal' plays C:0.7" }).waitFor({ timeout: 5000 });
    // the server's words are the page's (the server refuses before it queues anything)
    for (const [body, shown] of [[{ name: 'strategies', goals: 'C:0.7' }, '#goals-msg'], [{ name: 'strategies', samples: 100000 }, null]]) {
      const r = await fetch(`${t.base}/api/v1/experiments`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(body) });
      const detail = (await r.json()).detail;
      assert(r.status === 400, `server took ${JSON.stringify(body)}: ${r.status}`);
      if (shown) assert(detail === await ex.locator(shown).innerText(), `server: ${detail}`);
      else assert(detail === 'samples: must be an integer in [1, 5000], got 100000', `server: ${detail}`);
    }
    await ex.locator('#samples').fill('100000');
    await ex.locator('#form-msg', { hasText: 'samples: must be an integer in [1, 5000], got 100000' }).waitFor({ timeout: 5000 });
    await ex.getByRole('button', { name: 'Start' }).click();
    await ex.waitForTimeout(300);
    assert(posts.length === 0, 'nothing sent');
    await ex.locator('#decide').selectOption('ms');
    await ex.locator('#budget').fill('60000');
    await ex.locator('#samples').fill('10');
    await ex.locator('#form-msg', { hasText: 'budget_ms: must be a number in (0, 10000], got 60000' }).waitFor({ timeout: 5000 });
    await ex.locator('#goals').fill('C:0.5 F:0.5 D:0.5 E:1');
  });
  let id = null;
  await step('experiments: "ms per decision" sends budget_ms; the run has its own URL and files', async () => {
    await ex.locator('#name').selectOption('progress');
    await ex.locator('#runs').fill('1');
    await ex.locator('#samples').fill('12');
    await ex.locator('#budget').fill('2');
    await ex.locator('#jobs').fill('1');
    await ex.getByRole('button', { name: 'Start' }).click();
    await ex.waitForFunction(() => /experiment=/.test(location.hash));
    const body = posts.at(-1);
    assert(body.budget_ms === 2 && !('budget' in body), `posted ${JSON.stringify(body)}`);
    id = new URLSearchParams(new URL(ex.url()).hash.slice(1)).get('experiment');
    await ex.locator('#report:not([hidden])').waitFor({ timeout: 180000 });
    const again = await t.context.newPage();
    t.guard(again, 'experiment-link');
    await again.goto(`${t.base}/experiments.html#experiment=${id}`);
    await again.locator('#cur-name', { hasText: id }).waitFor();
    await again.locator('#exp-text', { hasText: 'done' }).waitFor();
    await again.close();
    const files = await fetch(`${t.base}/api/v1/experiments/${id}/files`);
    if (files.status === 404) return; // a server without the files route: the page hides them
    await ex.locator('#files-list a', { hasText: 'curves.csv' }).waitFor({ timeout: 10000 });
    const href = await ex.locator('#files-list a', { hasText: 'curves.csv' }).getAttribute('href');
    const csv = await (await fetch(`${t.base}${href}`)).text();
    assert(csv.startsWith('run,sample,real_precision,estimated_precision'), `curves.csv: ${csv.slice(0, 80)}`);
    await ex.screenshot({ path: `${t.artifacts}/experiments-files.png`, fullPage: true });
  });
  await step('experiments: a restart mid-run shows "interrupted at N/M" and offers to run it again', async () => {
    await ex.locator('#name').selectOption('strategies');
    await ex.locator('#runs').fill('20');
    await ex.locator('#samples').fill('100');
    await ex.locator('#decide').selectOption('candidates');
    await ex.locator('#budget').fill('20');
    await ex.getByRole('button', { name: 'Start' }).click();
    await ex.locator('#exp-text', { hasText: /running: \d+ \/ \d+/ }).waitFor({ timeout: 30000 });
    const runId = new URLSearchParams(new URL(ex.url()).hash.slice(1)).get('experiment');
    await t.restart();
    await ex.reload();
    await ex.locator('#exp-text', { hasText: /^interrupted/ }).waitFor({ timeout: 30000 });
    assert(await ex.locator('#rerun').isVisible(), 'Run again offered');
    const again = ex.waitForRequest((r) => r.method() === 'POST' && r.url().endsWith('/api/v1/experiments'));
    await ex.locator('#rerun').click();
    const body = JSON.parse((await again).postData());
    assert(body.name === 'strategies' && body.runs === 20 && body.samples === 100, `re-posted ${JSON.stringify(body)}`);
    await ex.waitForFunction((old) => !location.hash.includes(old), runId);
    await ex.getByRole('button', { name: 'Cancel' }).click();
    await ex.locator('#exp-text', { hasText: /cancelled/ }).waitFor({ timeout: 30000 });
  });
  await ex.close();
  return id;
}

/** The compare page: a session's and an experiment's curves on one chart, at its own URL. */
export async function compare(t, experimentId) {
  const { page, step, assert } = t;
  await step('compare: a session and an experiment run overlaid; the URL reopens the comparison', async () => {
    const link = await page.locator('#compare-link').getAttribute('href');
    const p = await t.context.newPage();
    t.guard(p, 'compare');
    await p.goto(new URL(link, page.url()).href);
    await p.waitForFunction(() => Number(document.querySelector('#cmp-chart').dataset.series) >= 2, null, { timeout: 20000 });
    const files = experimentId ? await fetch(`${t.base}/api/v1/experiments/${experimentId}/files`) : { status: 404 };
    if (files.status !== 404) {
      await p.locator(`input[data-experiment="${experimentId}"]`).check();
      await p.waitForFunction(() => Number(document.querySelector('#cmp-chart').dataset.series) >= 4, null, { timeout: 20000 });
      assert(new URL(p.url()).hash.includes(`e=${experimentId}`), `hash: ${new URL(p.url()).hash}`);
    }
    const rows = await p.locator('#cmp-table tbody tr').count();
    await t.shot(p, 'compare');
    const url = p.url();
    await p.goto('about:blank');
    await p.goto(url);
    await p.waitForFunction((n) => document.querySelectorAll('#cmp-table tbody tr').length === n, rows, { timeout: 20000 });
    await p.close();
  });
}

/** The dark theme follows the system. */
export async function darkTheme(t) {
  const { step, assert } = t;
  await step('dark theme follows prefers-color-scheme (custom properties)', async () => {
    const p = await t.context.newPage();
    t.guard(p, 'dark');
    await p.emulateMedia({ colorScheme: 'dark' });
    await p.goto(t.teachingUrl());
    await t.until(p, 'live', (s) => s.connection === 'open');
    const bg = await p.evaluate(() => getComputedStyle(document.documentElement).backgroundColor);
    const panel = await p.evaluate(() => getComputedStyle(document.querySelector('.panel')).backgroundColor);
    assert(bg === 'rgb(11, 18, 32)' && panel === 'rgb(17, 26, 46)', `dark colours: body ${bg}, panel ${panel}`);
    await p.waitForTimeout(500);
    await t.shot(p, 'teaching-dark');
    await p.emulateMedia({ colorScheme: 'light' });
    const light = await p.evaluate(() => getComputedStyle(document.documentElement).backgroundColor);
    assert(light === 'rgb(248, 250, 252)', `light again: ${light}`);
    await p.close();
  });
}

// End-to-end step of issue 13 on the experiments page, run by tests/web/e2e.mjs after issue 15's
// experiment steps: imitation's and calibration's fields (attempts, body reaches and the ablations
// the server publishes in GET /limits) appear for those experiments only, an ablation left at
// "default" is not sent, and a chosen one reaches the run's options as the CLI flag of that name.
// `t` as in e2e-issue15.mjs.

/** The imitation and calibration fields of the experiments form. */
export async function ablations(t) {
  const { step, assert } = t;
  const ex = await t.context.newPage();
  t.guard(ex, 'experiments-13');
  const posts = [];
  ex.on('request', (r) => { if (r.method() === 'POST' && r.url().endsWith('/api/v1/experiments')) posts.push(JSON.parse(r.postData())); });
  await ex.goto(`${t.base}/experiments.html`);
  await step('experiments: imitation fields and the published ablations show for calibration only', async () => {
    await ex.locator('#name').selectOption('strategies');
    assert(await ex.locator('#imitation-fields').isHidden(), 'imitation fields hidden for strategies');
    await ex.locator('#name').selectOption('calibration');
    await ex.locator('#imitation-fields').waitFor({ state: 'visible', timeout: 5000 });
    const limits = await (await fetch(`${t.base}/api/v1/limits`)).json();
    const published = Object.keys(limits.experiments.ablations ?? {});
    assert(published.includes('time_filter') && published.includes('recalibrate_on'), `published: ${published}`);
    const selects = await ex.locator('#ablations select').count();
    assert(selects === published.length, `${selects} selects for ${published.length} ablations`);
    const filterOptions = await ex.locator('#ab-time_filter option').allInnerTexts();
    assert(filterOptions[0] === `default (${limits.experiments.ablations.time_filter.default})`, `first option: ${filterOptions[0]}`);
    await ex.locator('#attempts').fill('0');
    await ex.locator('#form-msg', { hasText: 'attempts: must be an integer in [1,' }).waitFor({ timeout: 5000 });
  });
  await step('experiments: a chosen ablation is sent and kept in the run\'s options; a default one is not sent', async () => {
    await ex.locator('#runs').fill('1');
    await ex.locator('#samples').fill('20');
    await ex.locator('#attempts').fill('4');
    await ex.locator('#body_reaches').fill('10');
    await ex.locator('#budget').fill('5');
    await ex.locator('#decide').selectOption('candidates');
    await ex.locator('#jobs').fill('1');
    await ex.locator('#ab-time_filter').selectOption('product');
    await ex.locator('#ab-variants').selectOption('false');
    await ex.getByRole('button', { name: 'Start' }).click();
    await ex.waitForFunction(() => /experiment=/.test(location.hash));
    const body = posts.at(-1);
    assert(body.name === 'calibration' && body.time_filter === 'product' && body.variants === false && body.attempts === 4 && body.body_reaches === 10,
      `posted ${JSON.stringify(body)}`);
    assert(!('recalibrate_on' in body) && !('self_evaluation' in body), `defaults sent: ${JSON.stringify(body)}`);
    const id = new URLSearchParams(new URL(ex.url()).hash.slice(1)).get('experiment');
    await ex.locator('#report:not([hidden])').waitFor({ timeout: 180000 });
    const run = await (await fetch(`${t.base}/api/v1/experiments/${encodeURIComponent(id)}`)).json();
    assert(run.status === 'done' && run.options.time_filter === 'product' && run.options.variants === false, `run: ${run.status} ${JSON.stringify(run.options)}`);
    if (!t.mock) { // the real server's run: the CLI ran with the flags
      const summary = await (await fetch(`${t.base}/api/v1/experiments/${encodeURIComponent(id)}/summary.json`)).json();
      assert(summary.config?.time_filter === 'product' && summary.config?.sound_variants === false, `config: ${JSON.stringify(summary.config)}`);
    }
  });
  await ex.close();
}

// The teaching page's job forms checked against the server's published limits before sending
// (lib/limits.js: the server's words); the message shows under the form and nothing is sent.
import { checkInteger, checkNumber, inputNumber } from '../lib/limits.js';

const $ = (id) => document.getElementById(id);
const hi = (v) => (Number.isFinite(v) ? v : Number.MAX_SAFE_INTEGER);

// → the first error text (shown under the form) or null.
function checkForm(msgId, checks) {
  let err = null;
  for (const c of checks) {
    err = c();
    if (err) break;
  }
  $(msgId).textContent = err ?? '';
  $(msgId).classList.toggle('bad', Boolean(err));
  return err;
}

/** limits(): the current GET /api/v1/limits reply (null: not published). */
export function formChecks(limits) {
  function exploreBody() {
    const per = inputNumber($('budget').value);
    const decide = $('decide').value;
    const budget = decide === 'auto' ? { budget_ms: 'auto' } : decide === 'budget' ? { budget_ms: per } : { candidates: per };
    return { strategy: $('strategy').value, samples: inputNumber($('samples').value), ...budget };
  }
  function checkExplore() {
    const x = limits()?.sessions?.explore ?? {};
    const b = exploreBody();
    return checkForm('explore-msg', [
      () => checkInteger('samples', b.samples, 1, hi(x.max_samples)),
      () => ('candidates' in b ? checkInteger('candidates', b.candidates, 1, hi(x.max_candidates)) : null),
      () => (typeof b.budget_ms === 'number' || b.budget_ms === null ? checkNumber('budget_ms', b.budget_ms, 1, hi(x.max_budget_ms)) : null),
    ]);
  }
  const checkBody = () => checkForm('body-msg', [() => checkInteger('reaches', inputNumber($('reaches').value), 1, hi(limits()?.sessions?.body?.max_reaches))]);
  const checkImitate = () => checkForm('imitate-msg', [() => checkInteger('repetitions', inputNumber($('repetitions').value), 1, hi(limits()?.sessions?.imitate?.max_repetitions))]);
  return { exploreBody, checkExplore, checkBody, checkImitate };
}

// Named throttles: throttle(name, ms, fn) runs fn at most once per `ms` for each name, trailing
// (a call while one is pending is dropped; the pending run happens `ms` after the previous run,
// or at once if that is past). `run` wraps each call (the page's error handling); `now` and
// `schedule` are injectable for tests.
export function createThrottles(run = (fn) => fn(), now = Date.now, schedule = setTimeout) {
  const state = new Map();
  return function throttle(name, ms, fn) {
    const t = state.get(name) ?? { last: -Infinity, timer: null };
    state.set(name, t);
    if (t.timer) return;
    const wait = Math.max(0, t.last + ms - now());
    t.timer = schedule(() => {
      t.timer = null;
      t.last = now();
      run(fn);
    }, wait);
  };
}

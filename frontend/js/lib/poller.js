// A sequential polling loop: the next run starts only after the previous one settled, so a slow
// server never gets a pile of overlapping requests. It pauses while the browser tab is hidden
// (no point refreshing what nobody sees, and it keeps an idle lab PC quiet).

export function startPoller(task, intervalMs) {
  let timer = null;
  let running = false;
  let stopped = false;

  function schedule(delayMs) {
    if (stopped || running || timer !== null || document.hidden) return;
    timer = setTimeout(run, delayMs);
  }

  async function run() {
    timer = null;
    running = true;
    const started = performance.now();
    try {
      await task();
    } catch (err) {
      // The task reports its own errors; one failure must not end the loop.
      console.warn("poll failed", err);
    }
    running = false;
    schedule(Math.max(0, intervalMs - (performance.now() - started)));
  }

  function onVisibility() {
    if (document.hidden) {
      clearTimeout(timer);
      timer = null;
    } else {
      schedule(0);
    }
  }

  document.addEventListener("visibilitychange", onVisibility);
  schedule(0);
  return {
    stop() {
      stopped = true;
      clearTimeout(timer);
      document.removeEventListener("visibilitychange", onVisibility);
    },
  };
}

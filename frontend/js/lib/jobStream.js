// Follows one job through its server-sent events (GET /jobs/{id}/events): `onUpdate(job)` for every
// `progress` event, and the returned promise resolves with the job of the `end` event.
//
// EventSource reconnects by itself after a dropped connection; the server then replays the current
// state, so nothing is lost. It gives up (readyState CLOSED) only when the server refuses the stream,
// e.g. 404 for an unknown job; then the job is read once by GET so the caller still gets an answer.

import { getJob, jobEventsUrl } from "../api/client.js";

const TERMINAL = new Set(["succeeded", "failed", "cancelled", "interrupted"]);

export const isFinished = (job) => TERMINAL.has(job.state);

export function watchJob(jobId, onUpdate) {
  let source;
  const done = new Promise((resolve, reject) => {
    source = new EventSource(jobEventsUrl(jobId));
    const parse = (event) => JSON.parse(event.data);
    source.addEventListener("progress", (event) => onUpdate(parse(event)));
    source.addEventListener("end", (event) => {
      source.close(); // otherwise EventSource would reconnect when the server ends the stream
      const job = parse(event);
      onUpdate(job);
      resolve(job);
    });
    source.addEventListener("error", () => {
      if (source.readyState !== EventSource.CLOSED) return; // reconnecting by itself
      getJob(jobId).then((job) => {
        onUpdate(job);
        if (isFinished(job)) resolve(job);
        else reject(new Error(`lost the progress stream of job ${jobId} (state ${job.state})`));
      }, reject);
    });
  });
  return { done, close: () => source.close() };
}

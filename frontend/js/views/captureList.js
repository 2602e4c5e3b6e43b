// The table of stored captures (GET /captures). Rows are sorted newest first, whatever order the
// server sends, so a fresh capture or import is always at the top.

import { listCaptures } from "../api/client.js";
import { byId, el } from "../lib/dom.js";
import { formatCreated } from "../lib/format.js";

function row(capture) {
  const cells = [
    String(capture.id),
    capture.source || "—",
    capture.status || "—",
    String(capture.frames),
    formatCreated(capture.created_at),
  ];
  const tr = el("tr", {}, ...cells.map((text) => el("td", { text })));
  tr.dataset.id = String(capture.id);
  tr.dataset.frames = String(capture.frames);
  tr.dataset.status = capture.status || "";
  tr.title = capture.kind ? `kind ${capture.kind}` : "";
  return tr;
}

export async function refreshCaptureList() {
  const status = byId("capture-list-status");
  try {
    const captures = await listCaptures();
    // ISO timestamps sort as strings; the id breaks ties (it grows with each capture).
    captures.sort((a, b) => String(b.created_at).localeCompare(String(a.created_at))
      || Number(b.id) - Number(a.id));
    byId("capture-list").replaceChildren(...captures.map(row));
    status.textContent = captures.length === 0 ? "no captures stored yet" : "";
  } catch (err) {
    // Shown beside the table, not in #message: a failed refresh must not hide the last action's outcome.
    status.textContent = `could not load the captures: ${err.message}`;
  }
}

// The one visible message area (#message). API errors show their message and, when the server
// names one, the field (and file/line for uploads), so the technician knows what to correct.

import { byId, el } from "./dom.js";

function show(kind, ...children) {
  const box = byId("message");
  box.className = `message ${kind}`;
  box.replaceChildren(...children);
  box.hidden = false;
  // In a short window the area may be scrolled away from the button that was pressed.
  box.scrollIntoView({ block: "nearest" });
}

export function showInfo(text) {
  show("info", el("span", { text }));
}

export function showError(err) {
  const parts = [el("span", { className: "text", text: err.message || String(err) })];
  if (err.field) {
    parts.push(" — field ", el("span", { className: "field", text: err.field }));
  }
  if (err.file) {
    const where = err.line ? `${err.file}, line ${err.line}` : err.file;
    parts.push(" — in ", el("span", { className: "file", text: where }));
  }
  if (err.code) parts.push(el("span", { className: "code", text: `(${err.code})` }));
  show("error", ...parts);
}

export function clearMessage() {
  const box = byId("message");
  box.hidden = true;
  box.replaceChildren();
}

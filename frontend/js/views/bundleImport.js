// "Import a capture bundle": a ZIP dropped on #bundle-drop or picked with #bundle-file is uploaded
// at once (POST /captures). The optional nominal µm/px is read at that moment, so the hint asks for
// it first. What the bundle must hold is the server's to check; its 4xx names file, line and field.

import { uploadCapture } from "../api/client.js";
import { byId } from "../lib/dom.js";

function readNominal() {
  const input = byId("bundle-um-per-px");
  const raw = input.value.trim();
  if (raw === "" && !input.validity.badInput) return null;
  const value = Number(raw);
  if (raw === "" || !Number.isFinite(value) || value <= 0) {
    const err = new Error("the nominal scale must be a positive number of µm per pixel");
    err.field = "nominal_um_per_px";
    throw err;
  }
  return value;
}

// `handlers`: onStart(file), onDone(file, created), onError(err). One upload at a time: a second
// drop while one is under way is refused rather than racing it.
export function bindBundleImport({ onStart, onDone, onError }) {
  const zone = byId("bundle-drop");
  const input = byId("bundle-file");
  let busy = false;

  async function upload(file) {
    if (busy) return;
    let nominal;
    try {
      nominal = readNominal();
    } catch (err) {
      input.value = "";
      onError(err);
      return;
    }
    busy = true;
    zone.classList.add("busy");
    onStart(file);
    try {
      onDone(file, await uploadCapture(file, nominal));
    } catch (err) {
      onError(err);
    } finally {
      busy = false;
      zone.classList.remove("busy");
      input.value = ""; // so picking the same file again (after fixing it) fires `change` again
    }
  }

  input.addEventListener("change", () => {
    if (input.files.length > 0) upload(input.files[0]);
  });
  // dragover must be cancelled, or the browser refuses the drop and opens the ZIP as a page.
  zone.addEventListener("dragover", (event) => {
    event.preventDefault();
    event.dataTransfer.dropEffect = "copy";
    zone.classList.add("over");
  });
  zone.addEventListener("dragleave", () => zone.classList.remove("over"));
  // A file dropped beside the zone would make the browser leave the page for the ZIP, abandoning the
  // progress of a running capture; outside the zone a drop of files is simply ignored.
  for (const type of ["dragover", "drop"]) {
    window.addEventListener(type, (event) => {
      if (event.dataTransfer && [...event.dataTransfer.types].includes("Files")) event.preventDefault();
    });
  }
  zone.addEventListener("drop", (event) => {
    event.preventDefault();
    zone.classList.remove("over");
    const file = event.dataTransfer.files[0];
    if (file) upload(file);
  });
}

// What every RigCal plot shares: the plotly config (offline, no logo, no cloud links) and a compact
// layout. plotly itself is lazy-loaded (lib/plotly.js), so plotting is async.

import { loadPlotly } from "../lib/plotly.js";

const CONFIG = { displaylogo: false, responsive: true, modeBarButtonsToRemove: ["select2d", "lasso2d"] };

export const baseLayout = (title) => ({
  title: { text: title, font: { size: 14 } },
  margin: { l: 60, r: 20, t: 40, b: 50 },
  height: 320,
  font: { family: "system-ui, DejaVu Sans, sans-serif", size: 12 },
  paper_bgcolor: "#fff",
  plot_bgcolor: "#fff",
});

export async function plot(node, data, layout) {
  const Plotly = await loadPlotly();
  await Plotly.react(node, data, layout, CONFIG);
  node.dataset.plotted = "true";
}

// A plot drawn while its tab was hidden has the default size; this fits it to its box once shown.
export function resizePlots(nodes) {
  if (!window.Plotly) return;
  for (const node of nodes) if (node.dataset.plotted === "true") window.Plotly.Plots.resize(node);
}

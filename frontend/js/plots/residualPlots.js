// The residual plots: the camera angle θ of every stitched pair of the paper's cross (eq. 11), and the
// full model's RMS residual per group of observations.
//
// θ per pair comes from paper_model.pairs, not from the registrations: a registration's theta_deg is
// the direction of its shift, atan2(dy, dx), which is θ only for a +x move (≈ 82° for a +y move,
// ≈ 174° for a −x one), while the paper's pairs carry θ reduced to the camera angle for both axes.

import { baseLayout, plot } from "./common.js";

const AXIS_COLOUR = { x: "#2456a6", y: "#b26a00" };

export function plotThetaPerPair(node, set) {
  const pairs = (set.paper_model && set.paper_model.pairs) || [];
  const traces = ["x", "y"].map((axis) => {
    const shown = pairs.map((p, index) => ({ p, index })).filter(({ p }) => p.axis === axis);
    return {
      type: "scatter", mode: "markers", name: `${axis} pairs`,
      x: shown.map(({ index }) => index),
      y: shown.map(({ p }) => p.theta_deg),
      text: shown.map(({ p }) => `frames ${p.index_a} → ${p.index_b}, ${p.n_inliers} inliers`
        + (p.ok ? "" : `, ${p.reason}`)),
      marker: { color: AXIS_COLOUR[axis], size: 7, symbol: shown.map(({ p }) => (p.ok ? "circle" : "x")) },
      hovertemplate: "pair %{x}: θ = %{y:.4f}°<br>%{text}<extra></extra>",
    };
  });
  const lines = [];
  const full = set.full_model && set.full_model.values && set.full_model.values.theta_deg;
  const paper = set.paper_model && set.paper_model.theta_deg;
  if (Number.isFinite(full)) lines.push({ y: full, name: "full model θ", dash: "solid" });
  if (Number.isFinite(paper)) lines.push({ y: paper, name: "paper model θ (x pairs)", dash: "dash" });
  for (const line of lines) {
    traces.push({
      type: "scatter", mode: "lines", name: line.name, x: [0, Math.max(pairs.length - 1, 1)],
      y: [line.y, line.y], line: { color: "#444", dash: line.dash, width: 1 }, hoverinfo: "name+y",
    });
  }
  const layout = {
    ...baseLayout("SIFT θ per stitched pair (paper eq. 11)"),
    xaxis: { title: { text: "pair index (paper's cross)" }, zeroline: false },
    yaxis: { title: { text: "θ (deg)" }, tickformat: ".3f" },
    legend: { orientation: "h", y: -0.25 },
    height: 340,
  };
  return plot(node, traces, layout);
}

// The three groups have different units (px for the overlap correspondences, µm for the ruler lines
// and the stage), so each bar is labelled with its unit rather than pretending to share one axis unit.
const GROUPS = [
  ["rms_corr_px", "correspondences", "px"],
  ["rms_line_um", "ruler lines", "µm"],
  ["rms_stage_um", "stage positions", "µm"],
];

export function plotResidualRms(node, set) {
  const stats = (set.full_model && set.full_model.stats) || {};
  const shown = GROUPS.filter(([key]) => Number.isFinite(stats[key]));
  const values = shown.map(([key]) => stats[key]);
  const trace = {
    type: "bar",
    x: shown.map(([, label, unit]) => `${label} (${unit})`),
    y: values,
    text: shown.map(([key, , unit]) => `${stats[key].toFixed(4)} ${unit}`),
    textposition: "outside",
    marker: { color: ["#2456a6", "#1f7a3a", "#b26a00"] },
    hovertemplate: "%{x}: %{text}<extra></extra>",
  };
  const layout = {
    ...baseLayout("Full model: RMS residual per group"),
    yaxis: { title: { text: "RMS (unit per bar)" }, rangemode: "tozero",
      range: [0, Math.max(...values, 1e-6) * 1.25] },
    showlegend: false,
  };
  return plot(node, [trace], layout);
}

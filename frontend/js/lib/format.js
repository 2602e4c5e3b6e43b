// Number formatting with units always attached: DESIGN.md forbids a bare number of unknown unit.

const UM = "\u00b5m";

// Two decimals: stage encoders resolve ~0.01–0.1 µm, so more digits would be noise.
export function formatUm(value) {
  if (value === null || value === undefined || Number.isNaN(value)) return "—";
  return `${Number(value).toFixed(2)} ${UM}`;
}

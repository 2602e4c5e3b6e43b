"""Paper 000's grid calibration, faithfully: line straightness (Table 1), θ, Δ and μ from consecutive
pairs (Tables 2–3) and the compensation of eq. 14–17 (docs/paper-notes.md)."""

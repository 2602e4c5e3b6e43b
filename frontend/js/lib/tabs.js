// Nav tabs: each .tab[data-tab] shows the .panel[data-panel] of the same name. `onChange` lets a
// view pause its polling while its panel is hidden (the live view must not stream unseen).

export function bindTabs(onChange = () => {}) {
  const tabs = [...document.querySelectorAll(".tab[data-tab]")];
  const panels = [...document.querySelectorAll(".panel[data-panel]")];

  function select(name) {
    for (const tab of tabs) tab.setAttribute("aria-selected", String(tab.dataset.tab === name));
    for (const panel of panels) panel.hidden = panel.dataset.panel !== name;
    onChange(name);
  }

  for (const tab of tabs) tab.addEventListener("click", () => select(tab.dataset.tab));
  return { select };
}

// The tab bar (Start, Live, Compare, Batch): ARIA tabs with arrow, Home and End keys.
// onSelect(name) runs after a tab is shown.

import { $ } from './dom.js';

export function initTabs(app, { onSelect }) {
  const tabs = [...document.querySelectorAll('[role=tab]')];
  const select = (tab, focus) => {
    for (const t of tabs) {
      const on = t === tab;
      t.setAttribute('aria-selected', String(on));
      t.tabIndex = on ? 0 : -1;
      $(t.getAttribute('aria-controls')).hidden = !on;
    }
    app.activeTab = tab.id.replace('tab-', '');
    if (focus) tab.focus();
    onSelect(app.activeTab);
  };
  tabs.forEach((t, i) => {
    t.addEventListener('click', () => select(t, false));
    t.addEventListener('keydown', (e) => {
      let j = null;
      if (e.key === 'ArrowRight') j = (i + 1) % tabs.length;
      if (e.key === 'ArrowLeft') j = (i - 1 + tabs.length) % tabs.length;
      if (e.key === 'Home') j = 0;
      if (e.key === 'End') j = tabs.length - 1;
      if (j !== null) { e.preventDefault(); select(tabs[j], true); }
    });
  });
  return { select: (name) => select($(`tab-${name}`), false) };
}

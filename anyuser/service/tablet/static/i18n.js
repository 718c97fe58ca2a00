// The page's words: one catalogue per language (i18n/<lang>.json, the same keys as en.json).
// t("key", {name: value}) fills {name}; the HTML names its texts with data-i18n* attributes.
let words = {};

/** Load the catalogue for the browser's language (English when there is none for it). */
export async function loadCatalogue() {
  const en = await (await fetch("i18n/en.json")).json();
  const lang = (navigator.language || "en").slice(0, 2).toLowerCase();
  let local = {};
  if (lang !== "en") {
    try {
      const r = await fetch(`i18n/${lang}.json`);
      if (r.ok) local = await r.json();
    } catch (e) { /* no catalogue for this language: English */ }
  }
  words = { ...en, ...local };
  document.documentElement.lang = Object.keys(local).length ? lang : "en";
}

/** The text for ``key`` with its {placeholders} filled; the key itself if the catalogue lacks it. */
export function t(key, vars = {}) {
  const s = words[key];
  if (s === undefined) return key;
  return s.replace(/\{(\w+)\}/g, (m, k) => (vars[k] === undefined ? m : String(vars[k])));
}

/** Whether the catalogue has ``key`` (an error code with its own words, say). */
export function has(key) { return Object.prototype.hasOwnProperty.call(words, key); }

/** Fill the page's texts: data-i18n (text), -aria (aria-label), -placeholder, -alt. */
export function applyTo(root) {
  for (const el of root.querySelectorAll("[data-i18n]")) el.textContent = t(el.dataset.i18n);
  for (const el of root.querySelectorAll("[data-i18n-aria]")) el.setAttribute("aria-label", t(el.dataset.i18nAria));
  for (const el of root.querySelectorAll("[data-i18n-placeholder]")) el.placeholder = t(el.dataset.i18nPlaceholder);
  for (const el of root.querySelectorAll("[data-i18n-alt]")) el.alt = t(el.dataset.i18nAlt);
  document.title = t("title");
}

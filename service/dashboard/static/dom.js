// Building DOM nodes safely: text is always a text node, never parsed as HTML.

const SVG_NS = "http://www.w3.org/2000/svg";

function applyAttrs(node, attrs) {
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === null || value === undefined || value === false) continue;
    if (key === "text") node.textContent = String(value);
    else if (key === "class") node.setAttribute("class", value);
    else if (key === "dataset") Object.assign(node.dataset, value);
    else if (key.startsWith("on") && typeof value === "function") {
      node.addEventListener(key.slice(2), value);
    } else if (key in node && !key.includes("-") && !(node instanceof SVGElement)) {
      node[key] = value; // properties: value, checked, disabled, href, type…
    } else node.setAttribute(key, value === true ? "" : String(value));
  }
}

function append(node, children) {
  for (const child of children.flat(Infinity)) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return node;
}

/** Replace ``node``'s children (null, undefined and false are skipped, unlike replaceChildren). */
export function fill(node, ...children) {
  node.replaceChildren();
  return append(node, children);
}

/** h("td", {class: "num"}, "text", otherNode): an HTML element. */
export function h(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  applyAttrs(node, attrs);
  return append(node, children);
}

/** An SVG element (attributes only, as strings). */
export function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG_NS, tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value !== null && value !== undefined) node.setAttribute(key, String(value));
  }
  return append(node, children);
}

export function slot(root, name) {
  return root.querySelector(`[data-slot="${name}"]`);
}

/** A table from column headers and rows of cells (strings, numbers or nodes). */
export function table(headers, rows, { caption, numeric = [] } = {}) {
  const isNumeric = (index) => numeric.includes(index);
  return h("div", { class: "table-wrap" },
    h("table", {},
      caption ? h("caption", { text: caption }) : null,
      h("thead", {}, h("tr", {}, headers.map((text, i) =>
        h("th", { scope: "col", class: isNumeric(i) ? "num" : null }, text)))),
      h("tbody", {}, rows.map((cells) => h("tr", {}, cells.map((cell, i) =>
        h("td", { class: isNumeric(i) ? "num" : null }, cell)))))));
}

/** Rows of "name: value" as a definition list. */
export function definitions(pairs) {
  return h("dl", { class: "defs" },
    pairs.map(([term, value]) => [h("dt", {}, term), h("dd", {}, value)]));
}

export function empty(text) {
  return h("p", { class: "muted" }, text);
}

/** Ask with the page's <dialog>; resolves true when the user confirms. */
export function confirmDialog(message, confirmLabel = "Confirm") {
  const dialog = document.getElementById("confirm");
  slot(dialog, "message").textContent = message;
  slot(dialog, "ok").textContent = confirmLabel;
  dialog.returnValue = "";
  return new Promise((resolve) => {
    dialog.addEventListener("close", () => resolve(dialog.returnValue === "ok"), { once: true });
    dialog.showModal();
  });
}

/** Read a form's named controls as an object of strings. */
export function formValues(form) {
  return Object.fromEntries(new FormData(form).entries());
}

/** Disable a form's submit button while ``work`` runs. */
export async function busy(form, work) {
  const button = form.querySelector("button[type=submit], button:not([type])");
  if (button) button.disabled = true;
  form.setAttribute("aria-busy", "true");
  try {
    return await work();
  } finally {
    if (button) button.disabled = false;
    form.removeAttribute("aria-busy");
  }
}

/** Show ``src`` enlarged in the page's zoom <dialog> (Escape or the button closes it). */
export function enlarge(src, alt) {
  const dialog = document.getElementById("zoom");
  const img = slot(dialog, "image");
  img.src = src;
  img.alt = alt;
  slot(dialog, "caption").textContent = alt;
  dialog.showModal();
}

/**
 * A figure for a PNG fetched with the token: a "Loading…" line until the image has loaded
 * (never a broken-image icon), then the image, which enlarges when clicked.
 * ``show(url)`` displays an object URL; ``fail(message)`` replaces the figure's content.
 */
export function plot(attrs, caption) {
  const img = h("img", { ...attrs, hidden: true });
  const wait = h("p", { class: "plot-wait muted small" }, "Loading the plot…");
  const zoom = h("button", {
    type: "button", class: "plot-zoom", hidden: true, title: "Click to enlarge",
    "aria-label": `Enlarge: ${attrs.alt || "plot"}`, onclick: () => enlarge(img.src, img.alt),
  }, img);
  const figure = h("figure", { class: "plot" }, wait, zoom,
    caption ? h("figcaption", {}, caption) : null);
  return {
    figure,
    img,
    show(url) {
      img.addEventListener("load", () => {
        img.hidden = false;
        zoom.hidden = false;
        wait.remove();
      }, { once: true });
      img.src = url;
    },
    fail(message) {
      fill(figure, h("p", { class: "error small" }, message));
    },
  };
}

// Number, time and id formatting for display.

export function num(value, digits = 4) {
  if (value === null || value === undefined) return "–";
  if (typeof value !== "number") return String(value);
  if (!Number.isFinite(value)) return String(value);
  if (value !== 0 && (Math.abs(value) >= 1e5 || Math.abs(value) < 1e-3)) {
    return value.toExponential(Math.max(digits - 1, 1));
  }
  return Number(value.toPrecision(digits)).toString();
}

export function percent(fraction) {
  if (typeof fraction !== "number" || !Number.isFinite(fraction)) return "–";
  return `${Math.round(Math.min(Math.max(fraction, 0), 1) * 100)} %`;
}

export function vector(values, digits = 4) {
  if (!Array.isArray(values)) return num(values, digits);
  return `[${values.map((v) => num(v, digits)).join(", ")}]`;
}

export function when(iso) {
  if (!iso) return "–";
  const date = new Date(iso);
  return Number.isNaN(date.getTime()) ? String(iso) : date.toLocaleString();
}

export function shortId(id) {
  return typeof id === "string" && id.length > 8 ? id.slice(0, 8) : String(id ?? "–");
}

/** A length in metres shown in millimetres with its unit ("0.634 mm"); the API stays in SI. */
export function mm(metres, digits = 3) {
  if (typeof metres !== "number" || !Number.isFinite(metres)) return "–";
  const value = metres * 1000;
  const text = Math.abs(value) >= 100 ? value.toFixed(1) : value.toPrecision(digits);
  return `${Number(text).toString()} mm`;
}

/** Millimetres without the unit (for table cells under a "(mm)" header). */
export function mmValue(metres, digits = 3) {
  return mm(metres, digits).replace(/ mm$/, "");
}

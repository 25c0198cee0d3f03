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

/** Three numbers "x, y, z" (commas or spaces) as an array, or null when it is not that;
 * ``sizes`` [3, 6] also takes a platform's pose "x, y, z, roll, pitch, yaw" (m, rad). */
export function parsePoint(text, sizes = [3]) {
  const parts = String(text).trim().split(/[\s,;]+/).filter(Boolean);
  if (!sizes.includes(parts.length)) return null;
  const values = parts.map(Number);
  return values.every(Number.isFinite) ? values : null;
}

/** Points one a line ("x, y, z"; with ``sizes`` [3, 6] also "x, y, z, roll, pitch, yaw"):
 * {points} or {error} naming the first bad line. */
export function parsePoints(text, sizes = [3]) {
  const points = [];
  const lines = String(text).split("\n");
  const wanted = sizes.length > 1 ? "three numbers x, y, z or six x, y, z, roll, pitch, yaw"
    : "three numbers x, y, z";
  for (let i = 0; i < lines.length; i += 1) {
    if (!lines[i].trim()) continue;
    const point = parsePoint(lines[i], sizes);
    if (point === null) return { error: `line ${i + 1}: ${wanted}, got “${lines[i].trim()}”` };
    points.push(point);
  }
  return { points };
}

export function pointsText(points) {
  return points.map((p) => p.map((v) => num(v, 6)).join(", ")).join("\n");
}

/** The seed's closed curve (centre [0, 0, 1] m, radii 2.8 and 1.5 m) where it fits the
 * robot's workspace box (or there is none), else one centred in the box at its mid height with
 * radii 35 % of the box's extent (as `cdpr-sag trajectories evaluate`). */
export function closedCurveIn(box) {
  const seed = { center: [0, 0, 1], radii: [2.8, 1.5] };
  if (!box) return seed;
  const [low, high] = [box.min, box.max];
  const fits = low[0] <= -2.8 && 2.8 <= high[0] && low[1] <= -1.5 && 1.5 <= high[1] &&
    low[2] <= 1 && 1 <= high[2];
  if (fits) return seed;
  return {
    center: [0, 1, 2].map((i) => round((low[i] + high[i]) / 2)),
    radii: [0, 1].map((i) => round(0.35 * (high[i] - low[i]))),
  };
}

/** Waypoints inside the box: a rectangle at 70 % of its extent, at mid height, closed. */
export function waypointsIn(box) {
  if (!box) return [[-2, -1, 1], [2, -1, 1], [2, 1, 1.5], [-2, 1, 1.5], [-2, -1, 1]];
  const c = [0, 1, 2].map((i) => (box.min[i] + box.max[i]) / 2);
  const d = [0, 1].map((i) => 0.35 * (box.max[i] - box.min[i]));
  return [[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]].map(([sx, sy]) =>
    [round(c[0] + sx * d[0]), round(c[1] + sy * d[1]), round(c[2])]);
}

function round(value) {
  return Number(value.toPrecision(6));
}

/** A model name for a training of ``robot``'s data: ``<robot>-sag``, unless a model of
 * another robot holds that name (the service would refuse it, 409): then -2, -3, … */
export function defaultModelName(robot, models) {
  const owner = new Map(models.map((m) => [m.name, m.robot_name]));
  const base = `${robot.slice(0, 56)}-sag`;
  let name = base;
  for (let n = 2; owner.has(name) && owner.get(name) !== robot; n += 1) name = `${base}-${n}`;
  return name;
}

/** "3 outside_box, 1 tension_infeasible": the reasons of the rows not ``ok`` (or their status
 * where the service gives no reason); empty when every row is ``ok``. */
export function reasonCounts(status, reason) {
  const counts = new Map();
  (status || []).forEach((s, i) => {
    if (s === "ok") return;
    const why = (reason && reason[i]) || s;
    counts.set(why, (counts.get(why) || 0) + 1);
  });
  return [...counts].map(([why, n]) => `${n} ${why}`).join(", ");
}

/** Where a platform's cables attach at ``pose`` [x, y, z] or [x, y, z, roll, pitch, yaw]
 * (m, rad): B_i = p + R b_i with R = Rz(yaw) Ry(pitch) Rx(roll), as the service
 * (docs/api.md, Rigid platforms); and its centre of mass, p + R c. */
export function platformPoints(platform, pose) {
  const [roll, pitch, yaw] = pose.length === 6 ? pose.slice(3) : [0, 0, 0];
  const [cr, sr, cp, sp, cy, sy] = [Math.cos(roll), Math.sin(roll), Math.cos(pitch),
    Math.sin(pitch), Math.cos(yaw), Math.sin(yaw)];
  const R = [
    [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
    [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
    [-sp, cp * sr, cp * cr],
  ];
  const place = (b) => R.map((row, k) => pose[k] + row[0] * b[0] + row[1] * b[1] + row[2] * b[2]);
  return { attachments: platform.attachments.map(place), center: place(platform.center_of_mass) };
}

/** The convex hull of 2-D points (x, y), counter-clockwise (Andrew's monotone chain): the
 * outline of a platform seen from above. */
export function hull(points) {
  const sorted = [...points].sort((a, b) => a[0] - b[0] || a[1] - b[1]);
  if (sorted.length < 3) return sorted;
  const cross = (o, a, b) => (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  const half = (list) => {
    const out = [];
    for (const p of list) {
      while (out.length >= 2 && cross(out[out.length - 2], out[out.length - 1], p) <= 0) out.pop();
      out.push(p);
    }
    return out.slice(0, -1);
  };
  return [...half(sorted), ...half([...sorted].reverse())];
}

// Robots: the team's robots, one robot's configuration and its wrench-feasible workspace
// (a horizontal slice, computed with the public IK route) or the map of a cable model's
// positioning error (the workspace route's PNG), and creation from a preset.

import * as api from "./api.js";
import { busy, definitions, empty, fill, formValues, h, plot, slot, svg, table } from "./dom.js";
import { mmValue, num, vector, when } from "./format.js";

const GRID = 41; // workspace slice: GRID x GRID poses, one IK request
// The positioning error map: the workspace route's grid over the robot's workspace box.
// 15 layers: 0.2 m apart over the paper robot's box (z 0.2 … 3 m), so z = 1 m is one of them.
const ERROR_GRID = { nx: 25, ny: 25, nz: 15 };
const QUANTITIES = [
  ["feasible", "wrench-feasible poses"],
  ["straight", "positioning error: straight cables"],
  ["decoupled", "positioning error: decoupled statics"],
];

export class RobotsView {
  constructor(root, ctx) {
    this.root = root;
    this.ctx = ctx;
    this.selected = null;
    const form = slot(root, "preset-form");
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(form, () => this.createFromPreset(form));
    });
  }

  show() {
    this.refresh();
  }

  async refresh() {
    const list = slot(this.root, "list");
    let robots;
    try {
      robots = await this.ctx.robots(true);
    } catch (error) {
      fill(list, h("p", { class: "error" }, error.message));
      return;
    }
    if (!robots.length) {
      fill(list, empty("No robots yet: create one from a preset below."));
      return;
    }
    const rows = robots.map((robot) => [
      h("button", {
        type: "button", class: "link", onclick: () => this.select(robot.name),
        "aria-pressed": String(this.selected === robot.name),
      }, robot.name),
      robot.revision,
      robot.anchors.length,
      when(robot.created_at),
    ]);
    fill(list, table(["Name", "Revision", "Cables", "Created"], rows,
      { numeric: [1, 2] }));
    if (this.selected === null) this.select(robots[0].name);
  }

  async createFromPreset(form) {
    const { preset, name } = formValues(form);
    try {
      const robot = await api.post(`/robots/presets/${encodeURIComponent(preset)}`, undefined,
        { name: name.trim() || undefined });
      this.ctx.notify(`Robot ${robot.name} revision ${robot.revision} created.`);
      this.selected = robot.name;
      this.ctx.emit("robots-changed");
      await this.refresh();
      await this.select(robot.name);
    } catch (error) {
      this.ctx.notify(`Could not create the robot: ${error.message}`, "error");
    }
  }

  async select(name) {
    this.selected = name;
    for (const button of slot(this.root, "list").querySelectorAll("button.link")) {
      button.setAttribute("aria-pressed", String(button.textContent === name));
    }
    const detail = slot(this.root, "detail");
    let robot;
    try {
      robot = await api.get(`/robots/${encodeURIComponent(name)}`);
    } catch (error) {
      fill(detail, h("h2", {}, "Configuration"), h("p", { class: "error" },
        error.message));
      return;
    }
    fill(detail, ...configuration(robot), physicsReport(robot), workspaceSection(robot, this.ctx));
  }
}

/** The revision's physics report: what straight cables and the decoupled statics cost at the
 * effector over its workspace, and the default statics it chose (issue 19). */
function physicsReport(robot) {
  const report = robot.physics_report;
  const chosen = `${robot.statics} (${robot.statics_source === "client" ? "set when registered"
    : robot.statics_source === "report" ? "chosen by the report" : "the default"})`;
  if (!report) {
    return h("section", { class: "subsection", dataset: { testid: "physics-report" } },
      h("h3", {}, "Physics report"), definitions([["Default statics", chosen]]));
  }
  const errors = report.position_error;
  const pair = (e) => (e && e.max !== null ? `${mmValue(e.max)} / ${mmValue(e.p99)} mm` : "–");
  return h("section", { class: "subsection", dataset: { testid: "physics-report" } },
    h("h3", {}, "Physics report"),
    h("p", { class: "small muted" },
      `Where the effector settles (the exact coupled statics) for the lengths each model pays ` +
      `out, over ${report.sample.compared} poses of a grid of the ` +
      (report.sample.box_source === "anchors" ? "anchors' footprint" : "workspace box") +
      ": max / p99."),
    definitions([
      ["Default statics", chosen],
      ["Straight cables", pair(errors.straight)],
      ["Decoupled statics", pair(errors.decoupled)],
      ["Coupled statics", "exact (0 mm)"],
      ["Sag", report.sag.max === null ? "–"
        : `up to ${mmValue(report.sag.max)} mm (p99 ${mmValue(report.sag.p99)} mm)`],
      ["Why", report.reason],
    ]));
}

function cableText(cable) {
  return `ρ = ${num(cable.linear_density)} kg/m, ` +
    (cable.axial_stiffness === null ? "inextensible" : `EA = ${num(cable.axial_stiffness)} N`) +
    (cable.diameter ? `, ⌀ ${num(cable.diameter)} m` : "");
}

function configuration(robot) {
  const cable = robot.cable;
  const anchors = table(["Cable", "x (m)", "y (m)", "z (m)"],
    robot.anchors.map((point, i) => [i + 1, ...point.map((v) => num(v))]),
    { caption: "Anchors (cable exit points)", numeric: [0, 1, 2, 3] });
  const box = robot.workspace_box;
  return [
    h("h2", {}, `${robot.name} `, h("span", { class: "muted" }, `revision ${robot.revision}`)),
    definitions([
      ["Id", h("code", {}, robot.id)],
      ["Cable", cableText(cable)],
      ["Tension limits", `${num(robot.tension_limits[0])} – ${num(robot.tension_limits[1])} N`],
      ["End-effector mass", `${num(robot.end_effector_mass)} kg`],
      ["External force", `${vector(robot.external_force)} N`],
      ["Gravity", `${num(robot.gravity)} m/s²`],
      ["Workspace box", box ? `${vector(box.min)} – ${vector(box.max)} m` : "not set"],
      ...(robot.cable_overrides || []).map((override, i) => (override === null ? null
        : [`Cable ${i + 1}`, cableText(override)])).filter(Boolean),
      ["Created", when(robot.created_at)],
    ]),
    anchors,
  ];
}

/** The region sampled: the anchors' footprint (a little inside it) and the workspace box. */
function bounds(robot) {
  const axis = (i) => robot.anchors.map((p) => p[i]);
  const box = robot.workspace_box;
  const low = [0, 1, 2].map((i) => Math.min(...axis(i)));
  const high = [0, 1, 2].map((i) => Math.max(...axis(i)));
  const inset = [0, 1].map((i) => 0.02 * (high[i] - low[i]));
  return {
    min: [0, 1, 2].map((i) => Math.min(low[i] + (inset[i] ?? 0), box ? box.min[i] : Infinity)),
    max: [0, 1, 2].map((i) => Math.max(high[i] - (inset[i] ?? 0), box ? box.max[i] : -Infinity)),
  };
}

function workspaceSection(robot, ctx) {
  const box = bounds(robot);
  const zDefault = Math.min(Math.max(1, box.min[2]), box.max[2]);
  const figure = h("figure", { class: "workspace", dataset: { testid: "workspace" } });
  const form = h("form", { class: "inline-form" },
    h("div", { class: "field" },
      h("label", { for: "ws-z" }, "Height z (m)"),
      h("input", { id: "ws-z", name: "z", type: "number", step: "any", value: zDefault })),
    h("div", { class: "field" },
      h("label", { for: "ws-quantity" }, "Show"),
      h("select", { id: "ws-quantity", name: "quantity" },
        ...QUANTITIES.map(([value, text]) => h("option", { value }, text)))),
    h("button", { type: "submit" }, "Plot workspace"));
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const z = Number(form.elements.z.value);
    const quantity = form.elements.quantity.value;
    busy(form, () => (quantity === "feasible" ? plotWorkspace(robot, box, z, figure, ctx)
      : plotPositionError(robot, quantity, z, figure, ctx)));
  });
  queueMicrotask(() => busy(form, () => plotWorkspace(robot, box, zDefault, figure, ctx)));
  return h("section", { class: "subsection" },
    h("h3", {}, "Workspace"),
    h("p", { class: "muted small" },
      "Poses of a horizontal slice that the inverse kinematics solves with tensions within " +
      "the limits (catenary cables, lp tensions), seen from above, with the anchors; or a " +
      "model's positioning error over the slice (mm): the distance of each pose to where the " +
      "end effector settles when the winches pay out that model's cable lengths."),
    form, figure);
}

async function plotWorkspace(robot, box, z, figure, ctx) {
  if (!Number.isFinite(z)) {
    ctx.notify("The height must be a number.", "error");
    return;
  }
  const [x0, y0] = box.min;
  const [x1, y1] = box.max;
  const poses = [];
  for (let j = 0; j < GRID; j += 1) {
    for (let i = 0; i < GRID; i += 1) {
      poses.push([x0 + ((x1 - x0) * i) / (GRID - 1), y0 + ((y1 - y0) * j) / (GRID - 1), z]);
    }
  }
  let answer;
  try {
    answer = await api.post(`/robots/${encodeURIComponent(robot.id)}/ik`,
      { poses, fields: ["residual_force"] });
  } catch (error) {
    fill(figure, h("p", { class: "error" }, error.message));
    return;
  }
  const feasible = answer.status.filter((s) => s === "ok").length;
  const xs = [x0, x1, ...robot.anchors.map((p) => p[0])];
  const ys = [y0, y1, ...robot.anchors.map((p) => p[1])];
  const [minX, maxX, minY, maxY] = [Math.min(...xs), Math.max(...xs), Math.min(...ys),
    Math.max(...ys)];
  const pad = 0.08 * Math.max(maxX - minX, maxY - minY, 1e-9);
  const width = maxX - minX + 2 * pad;
  const height = maxY - minY + 2 * pad;
  // y grows upwards in the robot's frame, downwards in SVG.
  const tx = (x) => x - minX + pad;
  const ty = (y) => maxY + pad - y;
  const cellW = (x1 - x0) / (GRID - 1) || 1e-3;
  const cellH = (y1 - y0) / (GRID - 1) || 1e-3;
  const cells = poses.map((pose, k) => svg("rect", {
    x: tx(pose[0]) - cellW / 2, y: ty(pose[1]) - cellH / 2, width: cellW, height: cellH,
    class: answer.status[k] === "ok" ? "ws-ok" : "ws-out",
  }));
  const marker = Math.max(width, height) * 0.018;
  const anchors = robot.anchors.map((p, i) => svg("g", {},
    svg("circle", { cx: tx(p[0]), cy: ty(p[1]), r: marker, class: "ws-anchor" }),
    svg("text", { x: tx(p[0]) + marker * 1.4, y: ty(p[1]) - marker * 1.4,
      "font-size": marker * 2.6, class: "ws-label" }, `A${i + 1}`)));
  const label = `Workspace slice at z = ${num(z)} m: ${feasible} of ${poses.length} poses ` +
    "feasible (green); dashed: the workspace box.";
  fill(figure,
    svg("svg", { viewBox: `0 0 ${width} ${height}`, role: "img", "aria-label": label,
      class: "ws-plot", preserveAspectRatio: "xMidYMid meet" },
    ...cells,
    robot.workspace_box ? svg("rect", {
      x: tx(robot.workspace_box.min[0]), y: ty(robot.workspace_box.max[1]),
      width: robot.workspace_box.max[0] - robot.workspace_box.min[0],
      height: robot.workspace_box.max[1] - robot.workspace_box.min[1], class: "ws-box",
      "stroke-width": Math.max(width, height) * 0.004 }) : null,
    ...anchors),
    h("figcaption", { class: "small" }, label,
      ` Sampled x ${num(x0)} … ${num(x1)} m, y ${num(y0)} … ${num(y1)} m.`));
}

/** The positioning error of ``model`` over the workspace box's layer nearest ``z`` (PNG). */
async function plotPositionError(robot, model, z, figure, ctx) {
  if (!Number.isFinite(z)) {
    ctx.notify("The height must be a number.", "error");
    return;
  }
  if (!robot.workspace_box) {
    fill(figure, h("p", { class: "error" },
      "This robot has no workspace box: the positioning error map grids it."));
    return;
  }
  const label = `Positioning error of ${model === "straight" ? "straight cables"
    : "the decoupled statics"} at z ≈ ${num(z)} m (mm; blank: outside the workspace)`;
  const shown = plot({ alt: label, dataset: { testid: "position-error-map" } },
    `${label}. Grid ${ERROR_GRID.nx} × ${ERROR_GRID.ny} × ${ERROR_GRID.nz} over the ` +
    "workspace box; the slice is its layer nearest z.");
  fill(figure, shown.figure);
  try {
    const image = await api.blob("GET", `/robots/${encodeURIComponent(robot.id)}/workspace`,
      { query: { quantity: "position_error", model, format: "png", z, ...ERROR_GRID } });
    shown.show(URL.createObjectURL(image));
  } catch (error) {
    shown.fail(error.message);
  }
}

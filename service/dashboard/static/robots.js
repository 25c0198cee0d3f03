// Robots: the team's robots, one robot's configuration (and the service's warnings about it)
// and its wrench-feasible workspace (a horizontal slice, computed with the public IK route) or
// the map of a cable model's or a surrogate's positioning error (the workspace route's PNG);
// registration of your own robot (a form or JSON, the 422's errors shown at their fields),
// editing (a new revision), archiving, and creation from a preset.

import * as api from "./api.js";
import {
  busy, confirmDialog, definitions, empty, fill, formValues, h, plot, slot, svg, table,
} from "./dom.js";
import {
  hull, mmValue, num, parsePoint, parsePoints, platformPoints, pointsText, reasonCounts, vector,
  when,
} from "./format.js";

const GRID = 41; // workspace slice: GRID x GRID poses, one IK request
// The positioning error map: the workspace route's grid over the robot's workspace box.
// 15 layers: 0.2 m apart over the paper robot's box (z 0.2 … 3 m), so z = 1 m is one of them.
const ERROR_GRID = { nx: 25, ny: 25, nz: 15 };
const QUANTITIES = [
  ["feasible", "wrench-feasible poses"],
  ["straight", "positioning error: straight cables"],
  ["decoupled", "positioning error: decoupled statics"],
  ["surrogate", "positioning error: a surrogate"],
];
// Where each field the API names (`errors[].field`, by prefix) is typed in the form.
const FIELD_INPUTS = [
  ["name", "name"], ["anchors", "anchors"],
  ["cable.linear_density", "linear_density"], ["cable.axial_stiffness", "axial_stiffness"],
  ["cable.diameter", "diameter"], ["cable", "linear_density"],
  ["tension_limits[1]", "tau_max"], ["tension_limits", "tau_min"],
  ["end_effector_mass", "end_effector_mass"],
  ["workspace_box.max", "box_max"], ["workspace_box", "box_min"], ["floor", "floor"],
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
    this.editor = new RobotEditor(slot(root, "robot-form"), ctx, (robot) => this.created(robot));
  }

  /** After a registration or a new revision: the list, the robot and its warnings. */
  async created(robot) {
    const warnings = robot.warnings || [];
    this.ctx.notify(`Robot ${robot.name} revision ${robot.revision} created` +
      (warnings.length ? ` with ${warnings.length} warning(s): see its configuration.` : "."),
    warnings.length ? "warn" : "info");
    this.selected = robot.name;
    this.ctx.emit("robots-changed");
    await this.refresh();
    await this.select(robot.name, robot);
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
      await this.select(robot.name, robot);
    } catch (error) {
      this.ctx.notify(`Could not create the robot: ${error.message}`, "error");
    }
  }

  async select(name, known = null) {
    this.selected = name;
    for (const button of slot(this.root, "list").querySelectorAll("button.link")) {
      button.setAttribute("aria-pressed", String(button.textContent === name));
    }
    // The robot shown (or being fetched) is not drawn again, so that a second click, or the
    // list's own first selection, never resets a form the user is filling in.
    if (!known && name === this.displayed) return;
    this.displayed = name;
    const token = (this.selectToken = (this.selectToken || 0) + 1);
    const detail = slot(this.root, "detail");
    let robot = known;
    try {
      robot = robot ?? await api.get(`/robots/${encodeURIComponent(name)}`);
    } catch (error) {
      if (token !== this.selectToken) return;
      this.displayed = null;
      fill(detail, h("h2", {}, "Configuration"), h("p", { class: "error" },
        error.message));
      return;
    }
    if (token !== this.selectToken) return; // another robot was chosen meanwhile
    const actions = h("div", { class: "actions" },
      h("button", { type: "button", class: "secondary", onclick: () => this.editor.edit(robot) },
        "Edit (new revision)"),
      h("button", { type: "button", class: "danger", onclick: () => this.archive(robot) },
        "Archive…"));
    fill(detail, ...configuration(robot), actions, physicsReport(robot),
      workspaceSection(robot, this.ctx));
  }

  /** Archive every revision of the robot's name (DELETE), after a confirmation. */
  async archive(robot) {
    const ok = await confirmDialog(`Archive robot ${robot.name} (every revision)? It leaves ` +
      "the robot lists and forms of your team (the API lists it with ?archived=true) and " +
      "takes no new IK, FK, datasets, trainings or paths; it stays readable, and its " +
      "datasets and models stay listed and downloadable.", "Archive");
    if (!ok) return;
    let answer;
    try {
      answer = await api.del(`/robots/${encodeURIComponent(robot.name)}`);
    } catch (error) {
      this.ctx.notify(`Could not archive ${robot.name}: ${error.message}`, "error");
      return;
    }
    const said = answer && typeof answer.detail === "string" ? ` ${answer.detail}` : "";
    this.ctx.notify(`Robot ${robot.name} archived.${said}`);
    if (this.editor.editing?.name === robot.name) this.editor.reset();
    this.selected = null;
    this.displayed = null;
    this.ctx.emit("robots-changed");
    fill(slot(this.root, "detail"), h("h2", {}, "Configuration"),
      h("p", { class: "muted" }, "Select a robot to see its configuration and workspace."));
    await this.refresh();
  }
}

/** The registration form: fields, or JSON; the 422's errors shown at the fields they name. */
class RobotEditor {
  constructor(form, ctx, done) {
    this.form = form;
    this.ctx = ctx;
    this.done = done;
    this.editing = null; // the robot whose next revision the form makes
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(form, () => this.submitFields());
    });
    slot(form, "robot-form-cancel").addEventListener("click", () => this.reset());
    slot(form, "json-from-form").addEventListener("click", () => {
      const { body } = this.fromFields(false);
      form.elements.json.value = JSON.stringify(body, null, 2);
    });
    slot(form, "json-submit").addEventListener("click", () => busy(form, () => this.submitJson()));
  }

  /** Fill the form with ``robot`` for its next revision (the name kept). */
  edit(robot) {
    this.clearErrors();
    this.editing = robot;
    const e = this.form.elements;
    e.name.value = robot.name;
    e.name.readOnly = true;
    e.anchors.value = pointsText(robot.anchors);
    e.linear_density.value = robot.cable.linear_density;
    e.axial_stiffness.value = robot.cable.axial_stiffness ?? "";
    e.diameter.value = robot.cable.diameter ?? "";
    [e.tau_min.value, e.tau_max.value] = robot.tension_limits;
    e.end_effector_mass.value = robot.end_effector_mass;
    e.box_min.value = robot.workspace_box ? robot.workspace_box.min.join(", ") : "";
    e.box_max.value = robot.workspace_box ? robot.workspace_box.max.join(", ") : "";
    e.floor.value = robot.floor ?? "";
    slot(this.form, "robot-form-title").textContent =
      `Edit ${robot.name}: revision ${robot.revision + 1}`;
    slot(this.form, "robot-form-submit").textContent = `Save revision ${robot.revision + 1}`;
    slot(this.form, "robot-form-cancel").hidden = false;
    this.form.scrollIntoView({ block: "start" });
    e.anchors.focus();
  }

  reset() {
    this.editing = null;
    this.form.reset();
    this.form.elements.name.readOnly = false;
    this.clearErrors();
    slot(this.form, "robot-form-title").textContent = "Register a robot";
    slot(this.form, "robot-form-submit").textContent = "Register robot";
    slot(this.form, "robot-form-cancel").hidden = true;
  }

  clearErrors() {
    for (const node of this.form.querySelectorAll("[data-error-for]")) fill(node);
    for (const input of this.form.querySelectorAll("[aria-invalid]")) {
      input.removeAttribute("aria-invalid");
    }
    slot(this.form, "robot-form-error").textContent = "";
  }

  /** The request body from the fields; ``errors`` for what cannot be read as numbers. */
  fromFields(strict = true) {
    const v = formValues(this.form);
    const errors = [];
    const number = (field, text, required = true) => {
      if (String(text).trim() === "") {
        if (required && strict) errors.push([field, "required"]);
        return null;
      }
      const value = Number(text);
      if (!Number.isFinite(value)) errors.push([field, "a number"]);
      return value;
    };
    const anchors = parsePoints(v.anchors);
    if (anchors.error) errors.push(["anchors", anchors.error]);
    else if (strict && anchors.points.length < 3) {
      errors.push(["anchors", "at least 3 anchors, one x, y, z a line"]);
    }
    const cable = { linear_density: number("linear_density", v.linear_density) };
    const stiffness = number("axial_stiffness", v.axial_stiffness, false);
    cable.axial_stiffness = stiffness;
    const diameter = number("diameter", v.diameter, false);
    if (diameter !== null) cable.diameter = diameter;
    const body = {
      name: v.name.trim(),
      anchors: anchors.points || [],
      cable,
      tension_limits: [number("tau_min", v.tau_min), number("tau_max", v.tau_max)],
      end_effector_mass: number("end_effector_mass", v.end_effector_mass),
    };
    if (strict && !body.name) errors.push(["name", "required"]);
    const low = v.box_min.trim();
    const high = v.box_max.trim();
    if (low || high) {
      const min = parsePoint(low);
      const max = parsePoint(high);
      if (!min) errors.push(["box_min", "three numbers x, y, z"]);
      if (!max) errors.push(["box_max", "three numbers x, y, z"]);
      body.workspace_box = { min: min || low, max: max || high };
    } else body.workspace_box = null;
    body.floor = number("floor", v.floor, false); // null: the service derives it
    // What the form does not show is kept from the revision being edited.
    const base = this.editing;
    if (base) {
      body.external_force = base.external_force;
      body.gravity = base.gravity;
      if (base.cable_overrides) body.cable_overrides = base.cable_overrides;
      if (base.platform) body.platform = base.platform;
      // A default statics the client chose is kept (else the service's report chooses again).
      if (base.statics_source === "client" && base.statics) body.statics = base.statics;
    }
    return { body, errors };
  }

  async submitFields() {
    this.clearErrors();
    const { body, errors } = this.fromFields();
    if (errors.length) {
      for (const [field, message] of errors) this.showError(field, message);
      this.focusFirstError();
      return;
    }
    await this.send(body, false);
  }

  async submitJson() {
    this.clearErrors();
    let body;
    try {
      body = JSON.parse(this.form.elements.json.value);
    } catch (error) {
      this.showError("json", `not JSON: ${error.message}`);
      this.form.elements.json.focus();
      return;
    }
    if (!body || typeof body !== "object" || Array.isArray(body)) {
      this.showError("json", "one JSON object: name, anchors, cable, tension_limits, …");
      return;
    }
    await this.send(body, true);
  }

  async send(body, asJson) {
    let robot;
    try {
      robot = await api.post("/robots", body);
    } catch (error) {
      const entries = error.problem?.errors;
      if (error.status === 422 && Array.isArray(entries) && entries.length) {
        for (const entry of entries) {
          if (asJson) this.showError("json", `${entry.field}: ${entry.message}`);
          else this.showApiError(entry);
        }
        slot(this.form, "robot-form-error").textContent =
          `Not registered: ${error.problem.detail || "invalid fields"}.`;
        this.focusFirstError();
      } else {
        slot(this.form, "robot-form-error").textContent = `Not registered: ${error.message}`;
      }
      return;
    }
    this.reset();
    this.form.elements.json.value = "";
    await this.done(robot);
  }

  /** An API error at the input holding its field; anchors' as "anchor 2: …". */
  showApiError(entry) {
    const field = String(entry.field || "");
    const found = FIELD_INPUTS.find(([prefix]) => field === prefix ||
      field.startsWith(`${prefix}.`) || field.startsWith(`${prefix}[`));
    if (!found) {
      this.showError(null, field ? `${field}: ${entry.message}` : entry.message);
      return;
    }
    const anchor = /^anchors\[(\d+)\]/.exec(field);
    const prefix = anchor ? `anchor ${Number(anchor[1]) + 1}: ` : "";
    this.showError(found[1], `${prefix}${entry.message}`);
  }

  showError(field, message) {
    const target = field === null ? null
      : this.form.querySelector(`[data-error-for="${field}"]`);
    if (!target) {
      const general = slot(this.form, "robot-form-error");
      general.textContent = [general.textContent, message].filter(Boolean).join(" ");
      return;
    }
    target.append(h("span", { class: "line" }, message));
    const input = this.form.elements[field];
    if (input) input.setAttribute("aria-invalid", "true");
  }

  focusFirstError() {
    const input = this.form.querySelector("[aria-invalid=true]");
    if (input) input.focus();
  }
}

/** The service's plausibility warnings about a robot (text, or {field, message}). */
function warningList(robot) {
  const warnings = robot.warnings || [];
  if (!warnings.length) return null;
  return h("div", { class: "warnings", role: "note", dataset: { testid: "robot-warnings" } },
    h("h3", {}, "Warnings"),
    h("ul", {}, warnings.map((w) => h("li", {}, typeof w === "string" ? w
      : [w.field ? h("code", {}, w.field) : null, w.field ? ": " : null,
        w.message ?? JSON.stringify(w)]))));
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

/** The robot's floor, or the one the service derives: min(0, lowest anchor, box bottom). */
function floorText(robot) {
  if (robot.floor !== null && robot.floor !== undefined) return `z = ${num(robot.floor)} m`;
  const box = robot.workspace_box;
  const lowest = Math.min(0, ...robot.anchors.map((p) => p[2]), box ? box.min[2] : Infinity);
  return `not set (z = ${num(lowest)} m: min(0, lowest anchor, box bottom))`;
}

function configuration(robot) {
  const cable = robot.cable;
  // A platform robot: each anchor beside the point of the platform its cable attaches to.
  const platform = robot.platform;
  const anchors = platform
    ? table(["Cable", "x (m)", "y (m)", "z (m)", "b x (m)", "b y (m)", "b z (m)"],
      robot.anchors.map((point, i) => [i + 1, ...point.map((v) => num(v)),
        ...platform.attachments[i].map((v) => num(v))]),
      { caption: "Anchors A_i (world frame) and attachments b_i (platform frame)",
        numeric: [0, 1, 2, 3, 4, 5, 6] })
    : table(["Cable", "x (m)", "y (m)", "z (m)"],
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
      ["Floor", floorText(robot)],
      ...(platform ? [["Platform", `rigid, ${platform.attachments.length} attachments, ` +
        `centre of mass ${vector(platform.center_of_mass)} m; poses x, y, z, roll, pitch, yaw`]]
        : []),
      ...(robot.cable_overrides || []).map((override, i) => (override === null ? null
        : [`Cable ${i + 1}`, cableText(override)])).filter(Boolean),
      ["Created", when(robot.created_at)],
    ]),
    warningList(robot),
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
  const statics = robot.statics === "coupled" ? "coupled" : "decoupled"; // the robot's default
  const figure = h("figure", { class: "workspace", dataset: { testid: "workspace" } });
  const surrogateField = h("div", { class: "field", hidden: true },
    h("label", { for: "ws-surrogate" }, "Surrogate"),
    h("select", { id: "ws-surrogate", name: "surrogate" },
      h("option", { value: "" }, "loading the models…")));
  const form = h("form", { class: "inline-form" },
    h("div", { class: "field" },
      h("label", { for: "ws-z" }, "Height z (m)"),
      h("input", { id: "ws-z", name: "z", type: "number", step: "any", value: zDefault })),
    h("div", { class: "field" },
      h("label", { for: "ws-quantity" }, "Show"),
      h("select", { id: "ws-quantity", name: "quantity" },
        ...QUANTITIES.map(([value, text]) => h("option", { value }, text)))),
    surrogateField,
    h("div", { class: "field" },
      h("label", { for: "ws-statics" }, "Statics"),
      h("select", { id: "ws-statics", name: "statics" },
        h("option", { value: "decoupled", selected: statics === "decoupled" },
          "decoupled (the paper's)"),
        h("option", { value: "coupled", selected: statics === "coupled" }, "coupled (exact)"))),
    h("button", { type: "submit" }, "Plot workspace"));
  let surrogatesLoaded = false;
  form.elements.quantity.addEventListener("change", () => {
    const wanted = form.elements.quantity.value === "surrogate";
    surrogateField.hidden = !wanted;
    if (wanted && !surrogatesLoaded) {
      surrogatesLoaded = true;
      fillSurrogateSelect(form.elements.surrogate, robot.name);
    }
  });
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const z = Number(form.elements.z.value);
    const chosen = formValues(form);
    busy(form, () => (chosen.quantity === "feasible"
      ? plotWorkspace(robot, box, z, chosen.statics, figure, ctx)
      : plotPositionError(robot, { model: chosen.quantity, statics: chosen.statics,
        surrogate: chosen.surrogate }, z, figure, ctx)));
  });
  queueMicrotask(() => busy(form,
    () => plotWorkspace(robot, box, zDefault, statics, figure, ctx)));
  return h("section", { class: "subsection" },
    h("h3", {}, "Workspace"),
    h("p", { class: "muted small" },
      "Poses of a horizontal slice that the inverse kinematics solves with tensions within " +
      "the limits (catenary cables, lp tensions, the statics chosen), seen from above, with " +
      "the anchors; or a model's positioning error over the slice (mm): the distance of each " +
      "pose to where the end effector settles when the winches pay out that model's (straight " +
      "cables', the decoupled statics' or a registered surrogate's) cable lengths."),
    form, figure);
}

/** Options "name@alias" and "name/version" (latest) of the models of robot ``name``. */
export async function fillSurrogateSelect(select, name) {
  let models = [];
  try {
    models = await api.listAll("/models");
  } catch {
    models = [];
  }
  const options = [];
  for (const model of models.filter((m) => m.robot_name === name)) {
    for (const [alias, version] of Object.entries(model.aliases || {})) {
      options.push([`${model.name}@${alias}`, `${model.name}@${alias} (version ${version})`]);
    }
    if (model.latest_version) {
      options.push([`${model.name}/${model.latest_version}`,
        `${model.name}/${model.latest_version} (latest)`]);
    }
  }
  fill(select, ...(options.length ? options.map(([value, text]) => h("option", { value }, text))
    : [h("option", { value: "" }, "no model of this robot: train one (Models)")]));
}

async function plotWorkspace(robot, box, z, statics, figure, ctx) {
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
      { poses, fields: ["residual_force"], statics });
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
  const drawn = platformShape(robot, [(x0 + x1) / 2, (y0 + y1) / 2, z], tx, ty, marker);
  const label = `Workspace slice at z = ${num(z)} m: ${feasible} of ${poses.length} poses ` +
    `feasible (green, ${statics} statics); dashed: the workspace box.` +
    (drawn.length ? " The platform is drawn at the slice's centre (zero orientation, the " +
      "orientation of the slice's poses) with its cables." : "");
  const why = reasonCounts(answer.status, answer.reason);
  fill(figure,
    svg("svg", { viewBox: `0 0 ${width} ${height}`, role: "img", "aria-label": label,
      class: "ws-plot", preserveAspectRatio: "xMidYMid meet" },
    ...cells,
    robot.workspace_box ? svg("rect", {
      x: tx(robot.workspace_box.min[0]), y: ty(robot.workspace_box.max[1]),
      width: robot.workspace_box.max[0] - robot.workspace_box.min[0],
      height: robot.workspace_box.max[1] - robot.workspace_box.min[1], class: "ws-box",
      "stroke-width": Math.max(width, height) * 0.004 }) : null,
    ...drawn,
    ...anchors),
    h("figcaption", { class: "small" }, label,
      ` Sampled x ${num(x0)} … ${num(x1)} m, y ${num(y0)} … ${num(y1)} m.`,
      why ? ` Not feasible: ${why}.` : "",
      ...(answer.hints || []).map((hint) => ` ${hint}`)));
}

/** A platform robot's platform seen from above at ``pose`` (3 or 6 numbers): the outline of
 * its attachment points, its centre of mass and a cable from each anchor to its attachment;
 * nothing for a point mass. ``tx``, ``ty``: the plot's coordinates. */
function platformShape(robot, pose, tx, ty, marker) {
  if (!robot.platform) return [];
  const { attachments, center } = platformPoints(robot.platform, pose);
  const outline = hull(attachments.map((b) => [tx(b[0]), ty(b[1])]));
  const stroke = marker * 0.25;
  return [
    ...robot.anchors.map((a, i) => svg("line", { x1: tx(a[0]), y1: ty(a[1]),
      x2: tx(attachments[i][0]), y2: ty(attachments[i][1]), class: "ws-cable",
      "stroke-width": stroke })),
    svg("polygon", { points: outline.map((p) => p.join(",")).join(" "), class: "ws-platform",
      "stroke-width": stroke, "data-testid": "platform-outline" }),
    ...attachments.map((b) => svg("circle", { cx: tx(b[0]), cy: ty(b[1]), r: marker * 0.45,
      class: "ws-attachment" })),
    svg("circle", { cx: tx(center[0]), cy: ty(center[1]), r: marker * 0.6, class: "ws-center" }),
  ];
}

/** The positioning error of ``choice.model`` (straight, decoupled or surrogate, with
 * ``choice.surrogate``) over the workspace box's layer nearest ``z`` (PNG). */
async function plotPositionError(robot, choice, z, figure, ctx) {
  if (!Number.isFinite(z)) {
    ctx.notify("The height must be a number.", "error");
    return;
  }
  if (!robot.workspace_box) {
    fill(figure, h("p", { class: "error" },
      "This robot has no workspace box: the positioning error map grids it."));
    return;
  }
  const { model, statics, surrogate } = choice;
  if (model === "surrogate" && !surrogate) {
    fill(figure, h("p", { class: "error" },
      "Choose a surrogate (a registered model of this robot) for its positioning error."));
    return;
  }
  const what = { straight: "straight cables", decoupled: "the decoupled statics",
    surrogate: `surrogate ${surrogate}` }[model];
  const label = `Positioning error of ${what} at z ≈ ${num(z)} m (mm; blank: outside the ` +
    "workspace)";
  const shown = plot({ alt: label, dataset: { testid: "position-error-map" } },
    `${label}. Grid ${ERROR_GRID.nx} × ${ERROR_GRID.ny} × ${ERROR_GRID.nz} over the ` +
    `workspace box, ${statics} statics; the slice is its layer nearest z.`);
  fill(figure, shown.figure);
  const query = { quantity: "position_error", model, format: "png", z, statics, ...ERROR_GRID };
  if (model === "surrogate") query.surrogate = surrogate;
  try {
    const image = await api.blob("GET", `/robots/${encodeURIComponent(robot.id)}/workspace`,
      { query });
    shown.show(URL.createObjectURL(image));
  } catch (error) {
    shown.fail(error.message);
  }
}

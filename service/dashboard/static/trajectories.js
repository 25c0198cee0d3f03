// Trajectories: evaluate a closed curve (the seed's, or one inside the chosen robot's workspace
// box), the Table II path or your own waypoints for a robot, with the statics chosen and
// optionally against a registered surrogate; show the plot (PNG, fetched with the token) and
// the summary, and, for the models ticked, the positioning error along the path (a plot and a
// table in mm).

import * as api from "./api.js";
import { busy, empty, fill, formValues, h, plot, slot, table } from "./dom.js";
import {
  closedCurveIn, mm, mmValue, num, parsePoints, pointsText, reasonCounts, vector, waypointsIn,
} from "./format.js";

const POSITION_MODELS = { straight: "Straight cables", decoupled: "Decoupled statics",
  surrogate: "Surrogate", coupled: "Coupled statics (exact)" };

const SUMMARY_LABELS = {
  nodes: "Nodes",
  nodes_outside_workspace: "Nodes outside the workspace",
  min_sag: "Smallest sag",
  max_sag: "Largest sag",
  tension_jumps: "Tension jumps (nodes)",
  tension_jump_threshold: "Jump threshold per cable (N)",
  max_abs_error: "Largest |surrogate − exact|",
  max_error_node: "Node of the largest error",
  max_error_cable: "Cable of the largest error",
  rmse: "RMSE",
  rmse_per_cable: "RMSE per cable",
};
// Lengths in the summary (m in the API), shown in mm with the unit.
const IN_MM = new Set(["min_sag", "max_sag", "max_abs_error", "rmse", "rmse_per_cable"]);

function summaryValue(key, value) {
  if (key === "max_error_cable" && typeof value === "number") return `cable ${value + 1}`;
  if (IN_MM.has(key)) {
    return Array.isArray(value) ? value.map((v, i) => `${i + 1}: ${mm(v)}`).join(", ")
      : mm(value);
  }
  if (Array.isArray(value)) {
    if (!value.length) return "none";
    if (value.length > 12 && value.every(Number.isInteger)) {
      return `${value.length}: ${value.slice(0, 12).join(", ")}, …`;
    }
    return value.every(Number.isInteger) ? value.join(", ") : vector(value);
  }
  return num(value);
}

export class TrajectoriesView {
  constructor(root, ctx) {
    this.root = root;
    this.ctx = ctx;
    this.imageUrl = null;
    this.form = slot(root, "form");
    this.form.addEventListener("change", (event) => {
      if (event.target.name === "path") this.togglePathFields(true);
      if (event.target.name === "robot") {
        this.fillSurrogates();
        this.pathDefaults();
      }
    });
    this.form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(this.form, () => this.evaluate());
    });
    ctx.on("robots-changed", () => this.active && ctx.fillRobotSelects(root));
    ctx.on("models-changed", () => this.active && this.fillSurrogates());
  }

  async show() {
    this.active = true;
    try {
      await this.ctx.fillRobotSelects(this.root);
    } catch (error) {
      this.ctx.notify(error.message, "error");
    }
    await Promise.all([this.fillSurrogates(), this.pathDefaults()]);
  }

  /** The path's defaults for the chosen robot: a closed curve and waypoints inside its
   * workspace box (the seed's curve where it fits), set when the robot changes. */
  async pathDefaults() {
    const name = this.form.elements.robot.value;
    if (!name || name === this.defaultsFor) return;
    const robots = await this.ctx.robots().catch(() => []);
    const robot = robots.find((r) => r.name === name);
    if (!robot || this.form.elements.robot.value !== name) return;
    this.defaultsFor = name;
    const box = robot.workspace_box;
    const { center, radii } = closedCurveIn(box);
    const e = this.form.elements;
    [e.cx.value, e.cy.value, e.cz.value] = center;
    [e.a.value, e.b.value] = radii;
    e.waypoints.value = pointsText(waypointsIn(box));
  }

  hide() {
    this.active = false;
  }

  togglePathFields(chosen = false) {
    const kind = this.form.elements.path.value;
    slot(this.form, "ellipse-fields").hidden = kind !== "ellipse";
    slot(this.form, "table-fields").hidden = kind !== "table_ii";
    slot(this.form, "waypoint-fields").hidden = kind !== "waypoints";
    // Your waypoints are typed in the path parameters: open them.
    if (chosen && kind === "waypoints") this.form.querySelector("details.path-options").open = true;
  }

  /** Options "name@alias" for each alias and "name/version" for each latest version, of the
   * models of the chosen robot's name. */
  async fillSurrogates() {
    const select = this.form.elements.surrogate;
    const robot = this.form.elements.robot.value;
    let models = [];
    try {
      models = await api.listAll("/models");
    } catch {
      models = []; // no registry (yet) or no access: the exact model only
    }
    const previous = select.value;
    const options = [["", "none: exact model only"]];
    for (const model of models.filter((m) => !robot || m.robot_name === robot)) {
      for (const [alias, version] of Object.entries(model.aliases || {})) {
        options.push([`${model.name}@${alias}`, `${model.name}@${alias} (version ${version})`]);
      }
      if (model.latest_version) {
        options.push([`${model.name}/${model.latest_version}`,
          `${model.name}/${model.latest_version} (latest)`]);
      }
    }
    fill(select, ...options.map(([value, text]) => h("option", { value }, text)));
    if (options.some(([value]) => value === previous)) select.value = previous;
  }

  request() {
    const values = formValues(this.form);
    let path;
    if (values.path === "ellipse") {
      path = { type: "ellipse", center: [Number(values.cx), Number(values.cy), Number(values.cz)],
        radii: [Number(values.a), Number(values.b)], nodes: Number(values.nodes) };
    } else if (values.path === "waypoints") {
      // A platform robot's waypoints may carry an orientation (the service checks the robot).
      const read = parsePoints(values.waypoints, [3, 6]);
      if (read.error) return { error: read.error };
      if (read.points.length < 2) {
        return { error: "at least 2 waypoints, one x, y, z (or x, y, z, roll, pitch, yaw) a line" };
      }
      path = { type: "waypoints", points: read.points,
        nodes_per_segment: Number(values.nodes_per_segment) };
    } else path = { type: "table_ii", step: Number(values.step) };
    // A method left at "default" is not sent: the service then uses the surrogate's (the
    // physics of its dataset) or its own default; one sent that differs from the surrogate's
    // is a 422 that the page shows.
    const body = { path };
    if (values.cable_model) body.cable_model = values.cable_model;
    if (values.tension_method) body.tension_method = values.tension_method;
    if (values.statics) body.statics = values.statics;
    if (values.surrogate) body.surrogate = values.surrogate;
    const models = new FormData(this.form).getAll("position_error");
    if (models.length) body.position_error = models;
    return { robot: values.robot, plot: values.plot, body, label: values.path };
  }

  async evaluate() {
    const error = slot(this.form, "waypoint-fields").querySelector("[data-error-for]");
    fill(error);
    const request = this.request();
    if (request.error) {
      error.textContent = request.error;
      this.form.elements.waypoints.focus();
      return;
    }
    const { robot, plot: kind, body, label } = request;
    if (!robot) {
      this.ctx.notify("Create a robot first (Robots).", "error");
      return;
    }
    if (kind === "position_error" && !body.position_error) {
      this.ctx.notify("Tick at least one model under “Positioning error of” for that plot.",
        "error");
      return;
    }
    if (body.position_error?.includes("surrogate") && !body.surrogate) {
      this.ctx.notify("The surrogate's positioning error needs a surrogate: choose one.",
        "error");
      return;
    }
    const route = `/robots/${encodeURIComponent(robot)}/trajectories/evaluate`;
    this.ctx.clearNotice();
    let answer;
    let image;
    try {
      [answer, image] = await Promise.all([
        api.post(route, body),
        api.blob("POST", route, { body, query: { format: "png", plot: kind } }),
      ]);
    } catch (error) {
      this.ctx.notify(`Evaluation failed: ${error.message}`, "error");
      return;
    }
    this.render(answer, image, kind, label, body.surrogate);
  }

  render(answer, image, kind, label, surrogate) {
    const result = slot(this.root, "result");
    result.hidden = false;
    if (this.imageUrl) URL.revokeObjectURL(this.imageUrl);
    this.imageUrl = URL.createObjectURL(image);
    const pathName = { ellipse: "closed curve", table_ii: "Table II path",
      waypoints: "waypoints path" }[label];
    const figure = plot({ alt: `${kind} plot along the ${pathName} of ${answer.n_nodes} nodes`,
      dataset: { slot: "plot" } },
    `${answer.n_nodes} nodes, ${answer.cable_model} cables, ${answer.tension_method} tensions, ` +
      `${answer.statics} statics` + (surrogate ? `, surrogate ${surrogate}` : ""));
    fill(slot(result, "figure"), figure.figure);
    figure.show(this.imageUrl);
    const summary = answer.summary || {};
    const order = Object.keys(SUMMARY_LABELS);
    const rank = (key) => (order.includes(key) ? order.indexOf(key) : order.length);
    const pairs = Object.entries(summary)
      .filter(([key]) => key !== "position_error")
      .sort(([a], [b]) => rank(a) - rank(b))
      .map(([key, value]) => [SUMMARY_LABELS[key] || key, summaryValue(key, value)]);
    // What the service says about the request as a whole (e.g. a hint about units).
    const notes = (Array.isArray(answer.hints) ? answer.hints : []).filter(Boolean)
      .map((note) => (typeof note === "string" ? note : note.message ?? JSON.stringify(note)));
    const reasons = reasonCounts(answer.status, answer.reason);
    if (reasons) notes.push(`Nodes not solved: ${reasons}.`);
    fill(slot(result, "summary"),
      notes.length ? h("ul", { class: "warnings", role: "note" },
        notes.map((note) => h("li", {}, note))) : null,
      pairs.length ? table(["Quantity", "Value"], pairs) : empty("No summary."));
    fill(slot(result, "position-summary"), ...positionSummary(summary.position_error));
  }
}

/** The positioning error per model: max and RMSE in mm. */
function positionSummary(perModel) {
  if (!perModel) return [];
  const rows = Object.entries(perModel).map(([model, s]) => [
    POSITION_MODELS[model] || model, mmValue(s.max), mmValue(s.rmse)]);
  return [h("h3", {}, "Positioning error"),
    table(["Model", "Max (mm)", "RMSE (mm)"], rows,
      { caption: "Distance from each node to where the end effector settles with the " +
        "model's cable lengths", numeric: [1, 2] })];
}

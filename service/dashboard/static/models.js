// Models: the registry. Versions side by side with their metrics, aliases (moving
// `production` asks for confirmation), training curves and error histogram, exports, and a
// form that starts a training job.

import * as api from "./api.js";
import {
  busy, confirmDialog, definitions, empty, fill, formValues, h, plot, slot, table,
} from "./dom.js";
import { defaultModelName, mm, mmValue, num, shortId, when } from "./format.js";

const PRODUCTION = "production";
const MAX_SIDE_BY_SIDE = 6;
// [key, label, in millimetres, best is the largest]
const MEASURES = [["rmse", "RMSE (mm)", true, false], ["mae", "MAE (mm)", true, false],
  ["max_abs_error", "max |error| (mm)", true, false], ["r", "r", false, true]];
const SETTINGS = [["epochs", "Epochs"], ["mfs_per_input", "MFs per input"],
  ["mf_type", "Membership function"], ["method", "Training method"]];
const PLOTS = [["training_curves", "Training curves"], ["error_histogram", "Error histogram"],
  ["response_surface", "Response surface"]];

const modelPath = (name) => `/models/${encodeURIComponent(name)}`;
const versionPath = (name, version) => `${modelPath(name)}/versions/${version}`;

function mean(values) {
  const finite = (values || []).filter((v) => typeof v === "number" && Number.isFinite(v));
  return finite.length ? finite.reduce((a, b) => a + b, 0) / finite.length : null;
}

function settingText(value) {
  if (value === undefined || value === null) return "–";
  return Array.isArray(value) ? value.join(" × ") : String(value);
}

/** One metric of one version: the mean over cables (marked when it is the best of the
 * versions shown), and each cable underneath; lengths in mm. */
function metricCell(metrics, split, measure, inMm, best) {
  const values = metrics?.[split]?.[measure];
  if (!Array.isArray(values)) return "–";
  const show = (v) => (inMm ? mmValue(v) : num(v, 3));
  return h("span", { class: best ? "metric best" : "metric" },
    h("strong", {}, show(mean(values)), best ? h("span", { class: "best-mark" }, " ★ best") : null),
    h("span", { class: "small muted" }, values.map((v, i) => `${i + 1}: ${show(v)}`).join("  ")));
}

/** `cable_model/tension_method/statics` of a version: only versions of the same physics
 * predict the same quantity, so only they compete for ★ best. */
export function physicsKey(physics) {
  return ["cable_model", "tension_method", "statics"].map((k) => physics?.[k] || "?").join("/");
}

/** Indices of the best of ``versions`` by ``valueOf`` (lowest, or highest with ``largest``),
 * one per physics that has more than one version with a value. */
function bestIndices(versions, valueOf, largest = false) {
  const groups = new Map();
  versions.forEach((v, index) => {
    const value = valueOf(v);
    if (value === null || value === undefined) return;
    const key = physicsKey(v.physics);
    if (!groups.has(key)) groups.set(key, []);
    groups.get(key).push([index, value]);
  });
  const best = new Set();
  for (const members of groups.values()) {
    if (members.length < 2) continue;
    const [index] = members.reduce((a, b) => {
      const better = largest ? b[1] > a[1] : b[1] < a[1];
      return better ? b : a;
    });
    best.add(index);
  }
  return best;
}

/** The version's score at the effector, once scored (null: pending or never scored). */
function scoreOf(v) {
  const score = v.metrics?.position_error;
  return score?.status === "scored" ? score : null;
}

/** The surrogate's p99 and max on the scored poses, the key that ranks versions (then max). */
function rankValue(v) {
  const surrogate = scoreOf(v)?.poses?.surrogate;
  if (!surrogate || surrogate.p99 === null) return null;
  return surrogate.p99 + 1e-9 * surrogate.max;
}

/** "max / p99" of one model at one place of a score, in mm. */
function errorPair(errors) {
  if (!errors || errors.max === null || errors.max === undefined) return "–";
  return `${mmValue(errors.max)} / ${mmValue(errors.p99)}`;
}

export function gateText(v) {
  const score = v.metrics?.position_error;
  if (!score) return "not scored";
  if (score.status !== "scored") return "scoring…";
  return v.gate?.worse_than_straight
    ? `worse than straight cables (${v.gate.by} on ${v.gate.on})`
    : "no worse than straight cables";
}

/** "min_norm tensions · catenary · decoupled · sobol sampling", or what is unknown. */
export function physicsText(physics) {
  if (!physics) return "unknown (no dataset)";
  if (!physics.tension_method) return "unknown (uploaded measurements)";
  return `${physics.tension_method} tensions · ${physics.cable_model} · ${physics.statics}` +
    (physics.sampling ? ` · ${physics.sampling} sampling` : "");
}

export class ModelsView {
  constructor(root, ctx) {
    this.root = root;
    this.ctx = ctx;
    this.selected = null; // model name
    this.version = null; // selected version number
    this.imageUrls = []; // the selected version's plots
    this.compareUrls = []; // the side-by-side section's
    this.form = slot(root, "train-form");
    this.form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(this.form, () => this.train());
    });
    this.form.elements.robot_id.addEventListener("change", () => {
      this.fillDatasets();
      this.defaultName();
    });
    // The name follows the robot (`<robot>-sag`) until the user types one.
    this.form.elements.name.addEventListener("input", () => { this.nameTyped = true; });
    ctx.on("robots-changed", () => this.active && this.fillForm());
    ctx.on("datasets-changed", () => this.active && this.fillDatasets());
  }

  show() {
    this.active = true;
    this.fillForm();
    this.refresh();
  }

  hide() {
    this.active = false;
  }

  async fillForm() {
    try {
      await this.ctx.fillRobotSelects(this.form);
    } catch (error) {
      this.ctx.notify(error.message, "error");
    }
    await Promise.all([this.fillDatasets(), this.defaultName()]);
  }

  async defaultName() {
    const robot = this.form.elements.robot_id.value;
    if (this.nameTyped || !robot) return;
    const models = await api.listAll("/models").catch(() => []);
    if (!this.nameTyped && this.form.elements.robot_id.value === robot) {
      this.form.elements.name.value = defaultModelName(robot, models);
    }
  }

  /** Datasets of the chosen robot's name that are ready or being generated, newest first. */
  async fillDatasets() {
    const select = this.form.elements.dataset_id;
    const robot = this.form.elements.robot_id.value;
    let datasets = [];
    try {
      datasets = await api.listAll("/datasets");
    } catch {
      datasets = [];
    }
    this.datasetNames = new Map(datasets.map((d) => [d.id, d.name]));
    const usable = datasets.filter((d) => ["ready", "queued", "running"].includes(d.status) &&
      (!robot || d.robot_name === robot));
    const previous = select.value;
    fill(select, ...(usable.length
      ? usable.map((d) => h("option", { value: d.id, title: d.id },
        `${d.name} (${d.n_train} + ${d.n_check} points` +
        (d.status === "ready" ? ")" : `, ${d.status}: the training will wait)`)))
      : [h("option", { value: "" }, "no dataset of this robot: generate one (Datasets)")]));
    if (usable.some((d) => d.id === previous)) select.value = previous;
  }

  async train() {
    const values = formValues(this.form);
    if (!values.dataset_id) {
      this.ctx.notify("Generate a dataset of this robot first (Datasets).", "error");
      return;
    }
    const anfis = {
      epochs: Number(values.epochs), mfs_per_input: Number(values.mfs_per_input),
      mf_type: values.mf_type, method: values.method,
    };
    let submitted;
    try {
      submitted = await api.post("/models", {
        name: values.name.trim(), robot_id: values.robot_id, dataset_id: values.dataset_id, anfis,
      });
    } catch (error) {
      this.ctx.notify(`Could not start the training: ${error.message}`, "error");
      return;
    }
    this.ctx.notify(submitted.waits_for
      ? `Training of ${submitted.name} queued: it starts when the dataset is ready.`
      : `Training of ${submitted.name} started.`);
    this.ctx.track(submitted.job_id, `Training ${submitted.name}`, (job) => {
      if (job.status === "succeeded") {
        const version = job.result?.version;
        this.ctx.notify(`${submitted.name} version ${version} is registered.`);
        this.selected = submitted.name;
        this.version = version ?? null;
      } else {
        this.ctx.notify(`Training of ${submitted.name} ${job.status}` +
          (job.error ? `: ${job.error}` : "."), job.status === "cancelled" ? "info" : "error");
      }
      this.ctx.emit("models-changed");
      if (this.active) this.refresh();
    });
  }

  async refresh() {
    const list = slot(this.root, "list");
    let models;
    try {
      models = await api.listAll("/models");
    } catch (error) {
      fill(list, h("p", { class: "error" }, error.message));
      return;
    }
    if (!models.length) {
      fill(list, empty("No models yet: train one with the form."));
      slot(this.root, "detail").hidden = true;
      return;
    }
    fill(list, table(["Name", "Robot", "Versions", "Aliases"], models.map((model) => [
      h("button", { type: "button", class: "link", onclick: () => this.select(model.name),
        "aria-pressed": String(model.name === this.selected) }, model.name),
      model.robot_name,
      model.n_versions,
      Object.entries(model.aliases || {}).map(([alias, v]) => {
        const forced = model.forced_aliases?.[alias];
        return h("span", { class: "chip", title: forced
          ? `forced at ${forced.at}: ${forced.message}` : "" },
        `${alias} → ${v}${forced ? " (forced)" : ""}`);
      }),
    ]), { numeric: [2] }));
    const chosen = models.some((m) => m.name === this.selected) ? this.selected : models[0].name;
    await this.select(chosen, this.version);
  }

  async select(name, version = null) {
    if (name !== this.selected) version = null;
    this.selected = name;
    for (const button of slot(this.root, "list").querySelectorAll("button.link")) {
      button.setAttribute("aria-pressed", String(button.textContent === name));
    }
    const detail = slot(this.root, "detail");
    detail.hidden = false;
    let model;
    let versions;
    try {
      [model, versions] = await Promise.all([
        api.get(modelPath(name)),
        api.listAll(`${modelPath(name)}/versions`),
      ]);
    } catch (error) {
      fill(detail, h("p", { class: "error" }, error.message));
      return;
    }
    versions.sort((a, b) => b.version - a.version);
    const shown = versions.slice(0, MAX_SIDE_BY_SIDE);
    const settings = await this.settingsOf(name, shown);
    const aliases = model.aliases || {};
    if (!versions.some((v) => v.version === version)) {
      version = aliases[PRODUCTION] ?? versions[0]?.version ?? null;
    }
    this.version = version;
    fill(detail,
      h("h2", {}, model.name, " ", h("span", { class: "muted" }, `for ${model.robot_name}`)),
      model.description ? h("p", { class: "description" }, model.description) : null,
      versions.length ? this.sideBySide(model, shown, settings) : empty("No versions yet."),
      h("div", { dataset: { slot: "version" } }));
    if (version !== null) await this.showVersion(model, version);
  }

  /** The training settings of ``versions`` (one object each), by the compare route. */
  async settingsOf(name, versions) {
    if (versions.length < 2) return null;
    const numbers = versions.map((v) => v.version).join(",");
    try {
      return (await api.get(`${modelPath(name)}/compare`, { versions: numbers })).settings;
    } catch {
      return null; // the metrics are shown anyway
    }
  }

  sideBySide(model, versions, settings) {
    const aliases = model.aliases || {};
    const production = aliases[PRODUCTION];
    const header = ["", ...versions.map((v) => h("button", {
      type: "button", class: "link", "aria-pressed": String(v.version === this.version),
      onclick: () => this.showVersion(model, v.version),
      "aria-label": `Show version ${v.version}`,
    }, `Version ${v.version}`))];
    const rows = [
      ["Created", ...versions.map((v) => when(v.created_at))],
      ["Aliases", ...versions.map((v) => h("span", { class: "chips" },
        (v.aliases || []).map((alias) => h("span", {
          class: alias === PRODUCTION ? "chip production" : "chip" }, alias))))],
      ["", ...versions.map((v) => (v.version === production
        ? h("span", { class: "small muted" }, "in production")
        : h("button", {
          type: "button", class: "small", dataset: { testid: `promote-${v.version}` },
          onclick: () => this.moveAlias(model, PRODUCTION, v.version),
        }, "Make production")))],
      ["Dataset", ...versions.map((v) => (v.lineage?.dataset_id
        ? h("span", { title: v.lineage.dataset_id },
          this.datasetNames?.get(v.lineage.dataset_id) ?? shortId(v.lineage.dataset_id))
        : "–"))],
      ["Physics", ...versions.map((v) => physicsText(v.physics))],
      ...SETTINGS.filter(() => settings).map(([key, label]) =>
        [label, ...settings.map((setting) => settingText(setting?.[key]))]),
      ["Description", ...versions.map((v) => v.description || "–")],
      ["Tags", ...versions.map((v) => (v.tags || []).map((tag) => h("span", { class: "chip" }, tag)))],
    ];
    rows.push(...this.effectorRows(versions));
    for (const split of ["check", "train"]) {
      rows.push([h("strong", {}, `${split === "check" ? "Checking" : "Training"} data`),
        ...versions.map((v) => (v.metrics?.[split] ? `${v.metrics[split].n} points` : "–"))]);
      for (const [measure, label, inMm, largest] of MEASURES) {
        const best = bestIndices(versions, (v) => mean(v.metrics?.[split]?.[measure]), largest);
        rows.push([label, ...versions.map((v, index) =>
          metricCell(v.metrics, split, measure, inMm, best.has(index)))]);
      }
    }
    const trained = versions.filter((v) => v.source === "trained");
    let compared = null;
    if (trained.length > 1) {
      const numbers = trained.map((v) => v.version).join(",");
      const figure = plot({ alt: `Training curves of ${model.name} versions ${numbers} overlaid`,
        dataset: { plot: "compared_curves" } },
      `Training curves of versions ${numbers} (mean over cables)`);
      for (const url of this.compareUrls) URL.revokeObjectURL(url);
      this.compareUrls = [];
      this.loadImage(`${modelPath(model.name)}/compare/training_curves`, { versions: numbers },
        figure, this.compareUrls);
      compared = h("div", { class: "plots" }, figure.figure);
    }
    return h("section", { class: "subsection" },
      h("h3", {}, "Versions side by side"),
      h("p", { class: "small muted" },
        "At the effector: where the robot settles (exact physics) for the lengths each " +
        "model pays out, max / p99 in mm. Each metric: the mean over cables, then per cable. " +
        "★ marks the best version among those of the same physics."),
      table(header, rows, { caption: `Metrics of ${model.name}` }), compared);
  }

  /** Rows of the positioning error at the effector: the surrogate (★ best by p99, then max,
   * within one physics), straight cables and the exact model, on the scored poses and along
   * the standard paths, and the gate. */
  effectorRows(versions) {
    const best = bestIndices(versions, rankValue);
    const paths = [...new Set(versions.flatMap((v) => Object.keys(scoreOf(v)?.paths || {})))];
    const rows = [[h("strong", {}, "At the effector (mm)"),
      ...versions.map((v) => {
        const score = scoreOf(v);
        return score ? `${score.poses.n_poses} poses (${score.poses_source.replace("_", " ")})`
          : "–";
      })]];
    rows.push(["Surrogate max / p99", ...versions.map((v, index) => {
      const text = errorPair(scoreOf(v)?.poses?.surrogate);
      const mark = best.has(index);
      return h("span", { class: mark ? "metric best" : "metric", dataset: { testid: "effector" } },
        h("strong", {}, text, mark ? h("span", { class: "best-mark" }, " ★ best") : null));
    })]);
    rows.push(["Straight cables", ...versions.map((v) => errorPair(scoreOf(v)?.poses?.straight))]);
    rows.push(["Exact (its data)", ...versions.map((v) => errorPair(scoreOf(v)?.poses?.exact))]);
    for (const path of paths) {
      rows.push([`${path.replace("_", " ")}: surrogate / straight max`, ...versions.map((v) => {
        const errors = scoreOf(v)?.paths?.[path];
        return errors
          ? `${mmValue(errors.surrogate.max)} / ${mmValue(errors.straight.max)}` : "–";
      })]);
    }
    rows.push(["Gate", ...versions.map((v) => h("span", {
      class: v.gate?.worse_than_straight ? "error" : "",
      dataset: { testid: `gate-${v.version}` } }, gateText(v)))]);
    return rows;
  }

  async moveAlias(model, alias, version) {
    let from;
    try {
      from = (await api.get(modelPath(model.name))).aliases?.[alias];
    } catch (error) {
      this.ctx.notify(error.message, "error");
      return;
    }
    if (from === version) {
      this.ctx.notify(`${model.name}@${alias} is already version ${version}.`);
      return;
    }
    const moving = from === undefined ? `Point ${alias} of ${model.name} at version ${version}?`
      : `Move ${alias} of ${model.name} from version ${from} to version ${version}?`;
    if (!(await confirmDialog(moving, `Set ${alias}`))) return;
    const url = `${modelPath(model.name)}/aliases/${encodeURIComponent(alias)}`;
    let forced = false;
    try {
      await api.put(url, { version });
    } catch (error) {
      // The gate: a version worse than straight cables at the effector, or a move that
      // changes the physics every client of the alias gets. Say why and ask again.
      const reasons = (error.problem?.errors || []).filter((e) =>
        ["worse_than_straight", "physics_change"].includes(e.type));
      if (error.status !== 409 || !reasons.length) {
        this.ctx.notify(`Could not set ${alias}: ${error.message}`, "error");
        return;
      }
      const again = `${reasons.map((e) => e.message).join(". ")}. Move ${alias} anyway? ` +
        "(The move is recorded with the alias.)";
      if (!(await confirmDialog(again, `Move ${alias} anyway`))) return;
      try {
        await api.put(url, { version, force: true });
        forced = true;
      } catch (again) {
        this.ctx.notify(`Could not set ${alias}: ${again.message}`, "error");
        return;
      }
    }
    this.ctx.emit("models-changed");
    await this.refresh();
    this.ctx.notify(`${model.name}@${alias} is now version ${version}` +
      (forced ? " (forced past the gate)." : "."));
  }

  async showVersion(model, version) {
    this.version = version;
    const panel = slot(this.root, "version");
    if (!panel) return;
    for (const button of this.root.querySelectorAll("th button.link")) {
      button.setAttribute("aria-pressed", String(button.textContent === `Version ${version}`));
    }
    let detail;
    try {
      detail = await api.get(versionPath(model.name, version));
    } catch (error) {
      fill(panel, h("p", { class: "error" }, error.message));
      return;
    }
    for (const url of this.imageUrls) URL.revokeObjectURL(url);
    this.imageUrls = [];
    const settings = detail.settings || {};
    const aliasForm = h("form", { class: "inline-form" },
      h("div", { class: "field" }, h("label", { for: "alias-name" }, "Alias"),
        h("input", { id: "alias-name", name: "alias", required: true, value: "staging",
          pattern: "[A-Za-z][A-Za-z0-9._\\-]{0,63}" })),
      h("button", { type: "submit" }, `Point it at version ${version}`));
    aliasForm.addEventListener("submit", (event) => {
      event.preventDefault();
      const alias = aliasForm.elements.alias.value.trim();
      busy(aliasForm, () => this.moveAlias(model, alias, version));
    });
    const figures = PLOTS.map(([kind, title]) => {
      const figure = plot({ alt: `${title} of ${model.name} version ${version}`,
        dataset: { plot: kind } }, title);
      if (kind === "response_surface") {
        return h("div", {}, this.surfaceForm(model, version, detail, figure), figure.figure);
      }
      this.loadPlot(model.name, version, kind, figure);
      return figure.figure;
    });
    fill(panel, h("section", { class: "subsection" },
      h("h3", {}, `Version ${version}`),
      definitions([
        ["Source", detail.source],
        ["Training", Object.entries(settings).filter(([, v]) => typeof v !== "object")
          .map(([k, v]) => `${k} = ${v}`).join(", ") || "–"],
        ["Dataset", detail.lineage?.dataset_id ? h("code", {}, detail.lineage.dataset_id) : "–"],
        ["Physics", physicsText(detail.physics)],
        ["At the effector", this.effectorText(detail)],
        ["Robot revision", h("code", {}, detail.lineage?.robot_id ?? "–")],
        ["Job", detail.lineage?.job_id ? h("code", {}, detail.lineage.job_id) : "–"],
        ["Checksum", h("code", { class: "small" }, detail.checksum)],
      ]),
      h("div", { class: "actions" },
        h("button", { type: "button", class: "secondary",
          onclick: () => this.export(model.name, version, "fis", "zip") }, "Download FIS (zip)"),
        h("button", { type: "button", class: "secondary",
          onclick: () => this.export(model.name, version, "json", "json") }, "Download JSON")),
      aliasForm,
      h("div", { class: "plots" }, figures)));
  }

  /** One line: the surrogate's, straight cables' and the exact model's max / p99 (mm), and
   * the gate. */
  effectorText(detail) {
    const score = scoreOf(detail);
    if (!score) return gateText(detail);
    const p = score.poses;
    return h("span", { dataset: { testid: "version-effector" } },
      `surrogate ${errorPair(p.surrogate)} · straight ${errorPair(p.straight)} · exact ` +
      `${errorPair(p.exact)} mm (max / p99, ${p.n_poses} poses) — ${gateText(detail)}`);
  }

  /** The response surface's cable and height, and a button that draws it again. */
  surfaceForm(model, version, detail, figure) {
    const cables = detail.n_cables || 1;
    const form = h("form", { class: "inline-form surface-form" },
      h("div", { class: "field" }, h("label", { for: "rs-cable" }, "Cable"),
        h("select", { id: "rs-cable", name: "cable" },
          Array.from({ length: cables }, (_, i) => h("option", { value: i + 1 }, `cable ${i + 1}`)))),
      h("div", { class: "field" }, h("label", { for: "rs-z" }, "Height z (m)"),
        h("input", { id: "rs-z", name: "z", type: "number", step: "any",
          placeholder: "mid-workspace" })),
      h("button", { type: "submit", class: "secondary" }, "Draw"));
    const draw = () => {
      const values = formValues(form);
      const query = { cable: values.cable };
      if (values.z !== "") query.z = values.z;
      const where = values.z === "" ? "mid-workspace" : `z = ${values.z} m`;
      figure.img.alt = `Response surface of ${model.name} version ${version}, cable ` +
        `${values.cable}, ${where}`;
      return this.loadPlot(model.name, version, "response_surface", figure, query);
    };
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(form, draw);
    });
    queueMicrotask(draw);
    return form;
  }

  async loadPlot(name, version, kind, figure, query) {
    await this.loadImage(`${versionPath(name, version)}/plots/${kind}`, query, figure);
  }

  async loadImage(path, query, figure, urls = this.imageUrls) {
    try {
      const image = await api.blob("GET", path, { query });
      const url = URL.createObjectURL(image);
      urls.push(url);
      figure.show(url);
    } catch (error) {
      figure.fail(error.message);
    }
  }

  async export(name, version, format, extension) {
    try {
      const file = await api.download(`${versionPath(name, version)}/export`, { format },
        `${name}-v${version}.${extension}`);
      this.ctx.notify(`Downloaded ${file}.`, "info", 3000);
    } catch (error) {
      this.ctx.notify(`Export failed: ${error.message}`, "error");
    }
  }
}

// Datasets: generate one for a robot (a job) and list the team's datasets.

import * as api from "./api.js";
import { busy, empty, fill, formValues, h, slot, table } from "./dom.js";
import { shortId, when } from "./format.js";
import { statusBadge } from "./jobs.js";
import { physicsText } from "./models.js";

export class DatasetsView {
  constructor(root, ctx) {
    this.root = root;
    this.ctx = ctx;
    this.form = slot(root, "form");
    this.form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(this.form, () => this.generate());
    });
    ctx.on("robots-changed", () => this.active && ctx.fillRobotSelects(root));
    ctx.on("datasets-changed", () => this.active && this.refresh());
  }

  show() {
    this.active = true;
    this.ctx.fillRobotSelects(this.root).catch((error) => this.ctx.notify(error.message, "error"));
    this.refresh();
  }

  hide() {
    this.active = false;
  }

  async generate() {
    const values = formValues(this.form);
    if (!values.robot) {
      this.ctx.notify("Create a robot first (Robots).", "error");
      return;
    }
    const body = {
      n_train: Number(values.n_train), n_check: Number(values.n_check),
      sampling: values.sampling, cable_model: values.cable_model,
      tension_method: values.tension_method,
    };
    // Left out: the robot revision's default statics (its physics report's).
    if (values.statics !== "") body.statics = values.statics;
    if (values.seed !== "") body.seed = Number(values.seed);
    let submitted;
    try {
      submitted = await api.post(`/robots/${encodeURIComponent(values.robot)}/datasets`, body);
    } catch (error) {
      this.ctx.notify(`Could not start the dataset: ${error.message}`, "error");
      return;
    }
    this.ctx.notify(`Dataset ${shortId(submitted.dataset_id)} is being generated.`);
    this.ctx.track(submitted.job_id, `Dataset for ${values.robot}`, (job) => {
      this.ctx.notify(`Dataset ${shortId(submitted.dataset_id)}: ${job.status}.`,
        job.status === "failed" ? "error" : "info");
      this.ctx.emit("datasets-changed");
    });
    this.ctx.emit("datasets-changed");
  }

  async refresh() {
    const list = slot(this.root, "list");
    let datasets;
    try {
      datasets = await api.listAll("/datasets");
    } catch (error) {
      fill(list, h("p", { class: "error" }, error.message));
      return;
    }
    if (!datasets.length) {
      fill(list, empty("No datasets yet."));
      return;
    }
    fill(list, table(
      ["Name", "Robot", "Physics", "Train", "Check", "Cables", "Status", "Created"],
      datasets.map((dataset) => [
        h("span", { title: dataset.id, dataset: { testid: "dataset-name" } }, dataset.name),
        `${dataset.robot_name} (rev. ${dataset.robot_revision})`,
        physicsText(dataset.physics),
        dataset.n_train, dataset.n_check, dataset.n_cables,
        dataset.error ? h("span", {}, statusBadge(dataset.status), " ",
          h("span", { class: "error small" }, dataset.error)) : statusBadge(dataset.status),
        when(dataset.created_at),
      ]),
      { numeric: [3, 4, 5] }));
  }
}

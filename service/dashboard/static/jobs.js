// Jobs: the activity panel (jobs started from this page, polled every second until they end)
// and the Jobs view (the team's jobs, polled every second while the view is open).

import * as api from "./api.js";
import { definitions, empty, fill, h, slot, table } from "./dom.js";
import { mm, percent, shortId, when } from "./format.js";

const POLL_MS = 1000;
const TERMINAL = new Set(["succeeded", "failed", "cancelled"]);

export function isTerminal(job) {
  return TERMINAL.has(job.status);
}

function fraction(job) {
  if (job.status === "succeeded") return 1;
  const progress = job.progress || {};
  if (typeof progress.fraction === "number") return progress.fraction;
  if (progress.epochs) return (progress.epoch || 0) / progress.epochs;
  return job.status === "queued" ? 0 : null;
}

function meanOf(value) {
  if (!Array.isArray(value)) return value;
  const finite = value.filter((v) => typeof v === "number" && Number.isFinite(v));
  return finite.length ? finite.reduce((a, b) => a + b, 0) / finite.length : null;
}

/** "epoch 3/20 · train RMSE 0.634 mm · check RMSE 0.718 mm" from a job's progress. */
export function progressDetail(job) {
  const progress = job.progress || {};
  const parts = [];
  if (job.status === "queued" && job.depends_on) {
    parts.push(`waits for job ${shortId(job.depends_on)}`);
  }
  if (progress.stage && progress.stage !== "training") parts.push(String(progress.stage));
  if (progress.epochs) parts.push(`epoch ${progress.epoch ?? 0}/${progress.epochs}`);
  if (progress.points_total) {
    parts.push(`${progress.points_done ?? 0}/${progress.points_total} points`);
  }
  // Per-cable RMSEs: their mean (the jobs give it as *_mean too).
  for (const split of ["train", "check"]) {
    const rmse = progress[`${split}_rmse_mean`] ?? meanOf(progress[`${split}_rmse`]);
    if (typeof rmse === "number") parts.push(`${split} RMSE ${mm(rmse)}`);
  }
  return parts.join(" · ");
}

/** What a finished job made, in words ("paper-sag version 2", "dataset 1a2b3c4d"). */
export function resultText(job) {
  const result = job.result || {};
  if (result.scored) {
    return `scored ${result.name} version ${result.version}: ` +
      (result.gate?.worse_than_straight ? "worse than straight cables" : "no worse than straight");
  }
  if (result.name && result.version) return `made ${result.name} version ${result.version}`;
  if (result.dataset_id) return `made dataset ${shortId(result.dataset_id)}`;
  return "";
}

/** A progress bar with its percentage as text (the bar alone says nothing to a reader). */
export function progressBar(job) {
  const value = fraction(job);
  const bar = h("progress", { max: 1, "aria-label": `progress of job ${shortId(job.id)}` });
  if (value !== null) bar.value = value;
  return h("span", { class: "progress" }, bar,
    h("span", { class: "percent", dataset: { testid: "job-percent" } },
      value === null ? "…" : percent(value)));
}

/** The job's full id, a link to its details in the Jobs section. */
export function jobLink(jobId) {
  return h("a", { href: `#jobs/${encodeURIComponent(jobId)}`, class: "job-link" },
    h("code", { class: "id" }, jobId));
}

export function statusBadge(status) {
  return h("span", { class: `badge status-${status}` }, status);
}

function cancelButton(job, after) {
  if (isTerminal(job)) return null;
  return h("button", {
    type: "button", class: "small danger", disabled: job.cancel_requested,
    "aria-label": `Cancel job ${shortId(job.id)}`,
    onclick: async (event) => {
      event.currentTarget.disabled = true;
      try {
        await api.post(`/jobs/${encodeURIComponent(job.id)}/cancel`);
      } catch (error) {
        after(error);
        return;
      }
      after(null);
    },
  }, job.cancel_requested ? "Cancelling…" : "Cancel");
}

/** The jobs this page started: one line each in the activity panel, polled until they end. */
export class JobTracker {
  constructor(panel, notify) {
    this.panel = panel;
    this.list = slot(panel, "jobs");
    this.notify = notify;
    this.entries = new Map(); // job id -> {label, onDone, node, job}
    this.timer = null;
    slot(panel, "clear").addEventListener("click", () => this.clearFinished());
  }

  clearFinished() {
    for (const [jobId, entry] of this.entries) {
      if (isTerminal(entry.job)) {
        entry.node.remove();
        this.entries.delete(jobId);
      }
    }
    this.panel.hidden = this.entries.size === 0;
  }

  /** Follow ``jobId``; ``onDone(job)`` runs once when it ends. */
  track(jobId, label, onDone) {
    const node = h("li", { class: "activity-item", dataset: { jobId } });
    this.entries.set(jobId, { label, onDone, node, job: { id: jobId, status: "queued" } });
    this.list.prepend(node);
    this.panel.hidden = false;
    this.render(jobId);
    this.schedule(0);
  }

  /** Say a job's status changes and each quarter of its progress, not every poll. */
  announce(entry) {
    const job = entry.job;
    const value = fraction(job);
    const quarter = value === null ? null : Math.floor(value * 4);
    const said = entry.said || {};
    if (said.status === job.status && said.quarter === quarter) return;
    entry.said = { status: job.status, quarter };
    slot(this.panel, "announce").textContent = `${entry.label}: ${job.status}` +
      (value === null || isTerminal(job) ? "" : `, ${percent(value)}`);
  }

  render(jobId) {
    const entry = this.entries.get(jobId);
    const job = entry.job;
    this.announce(entry);
    const detail = job.error ? job.error : progressDetail(job);
    fill(entry.node,
      h("div", { class: "activity-head" },
        h("strong", {}, entry.label), statusBadge(job.status)),
      h("a", { href: `#jobs/${encodeURIComponent(jobId)}`, class: "small" },
        `job ${shortId(jobId)}…`),
      progressBar(job),
      detail ? h("div", { class: "small muted" }, detail) : null,
      cancelButton(job, (error) => this.afterCancel(error, jobId)));
  }

  afterCancel(error, jobId) {
    if (error) this.notify(`Cancel failed: ${error.message}`, "error");
    else this.notify(`Cancel requested for job ${shortId(jobId)}.`);
    this.schedule(0);
  }

  schedule(delay) {
    if (this.timer === null) this.timer = setTimeout(() => this.poll(), delay);
  }

  async poll() {
    this.timer = null;
    const open = [...this.entries].filter(([, entry]) => !isTerminal(entry.job));
    await Promise.all(open.map(async ([jobId, entry]) => {
      try {
        entry.job = await api.get(`/jobs/${encodeURIComponent(jobId)}`);
      } catch (error) {
        if (error.status === 404) entry.job = { ...entry.job, status: "failed", error: "gone" };
        return;
      }
      this.render(jobId);
      if (isTerminal(entry.job) && entry.onDone) {
        const done = entry.onDone;
        entry.onDone = null;
        done(entry.job);
      }
    }));
    if ([...this.entries.values()].some((entry) => !isTerminal(entry.job))) {
      this.schedule(POLL_MS);
    }
  }

  reset() {
    clearTimeout(this.timer);
    this.timer = null;
    this.entries.clear();
    fill(this.list);
    this.panel.hidden = true;
  }
}

/** The Jobs view: the team's jobs with filters, refreshed every second while visible. */
export class JobsView {
  constructor(root, ctx) {
    this.root = root;
    this.ctx = ctx;
    this.filters = slot(root, "filters");
    this.filters.addEventListener("change", () => this.refresh());
    this.filters.addEventListener("submit", (event) => event.preventDefault());
    this.timer = null;
    this.active = false;
  }

  show(jobId = null) {
    this.active = true;
    this.selected = jobId;
    this.refresh();
  }

  hide() {
    this.active = false;
    clearTimeout(this.timer);
    this.timer = null;
  }

  /** One job's details (``#jobs/<id>``): what was asked, its progress, result and error. */
  async showJob(jobId) {
    const panel = slot(this.root, "detail");
    panel.hidden = false;
    let job;
    try {
      job = await api.get(`/jobs/${encodeURIComponent(jobId)}`);
    } catch (error) {
      fill(panel, h("h2", {}, "Job"), h("p", { class: "error" }, error.message));
      return;
    }
    const json = (value) => (value ? h("pre", { class: "json" }, JSON.stringify(value, null, 2))
      : "–");
    fill(panel, h("h2", {}, `Job `, h("code", {}, job.id)),
      definitions([
        ["Kind", job.kind],
        ["Status", statusBadge(job.status)],
        ["Progress", [progressBar(job), " ", progressDetail(job)]],
        ["Waits for", job.depends_on ? jobLink(job.depends_on) : "–"],
        ["Made", resultText(job) || "–"],
        ["Error", job.error ? h("span", { class: "error" }, job.error) : "–"],
        ["Attempts", `${job.attempts} of ${job.max_attempts}`],
        ["Submitted", when(job.created_at)],
        ["Started", when(job.started_at)],
        ["Finished", when(job.finished_at)],
        ["Asked", json(job.params)],
        ["Result", json(job.result)],
      ]));
  }

  async refresh() {
    clearTimeout(this.timer);
    this.timer = null;
    if (document.hidden) { // a background tab: look again later, without a request
      if (this.active) this.timer = setTimeout(() => this.refresh(), POLL_MS);
      return;
    }
    const query = Object.fromEntries(new FormData(this.filters).entries());
    try {
      const page = await api.get("/jobs", { ...query, limit: 50 });
      this.render(page);
      slot(this.root, "updated").textContent =
        `${page.total} job(s); updated ${new Date().toLocaleTimeString()}`;
      if (this.selected) await this.showJob(this.selected);
      else slot(this.root, "detail").hidden = true;
    } catch (error) {
      slot(this.root, "updated").textContent = `Could not load jobs: ${error.message}`;
    }
    if (this.active && this.timer === null) {
      this.timer = setTimeout(() => this.refresh(), POLL_MS);
    }
  }

  render(page) {
    const list = slot(this.root, "list");
    if (!page.items.length) {
      fill(list, empty("No jobs yet."));
      return;
    }
    const rows = page.items.map((job) => [
      jobLink(job.id),
      job.kind,
      statusBadge(job.status),
      progressBar(job),
      job.error ? h("span", { class: "error" }, job.error)
        : [progressDetail(job), job.status === "succeeded" && resultText(job)]
          .filter(Boolean).join(" · "),
      when(job.created_at),
      cancelButton(job, (error) => {
        if (error) this.ctx.notify(`Cancel failed: ${error.message}`, "error");
        this.refresh();
      }),
    ]);
    fill(list, table(
      ["Job", "Kind", "Status", "Progress", "Details", "Submitted", ""], rows));
  }
}

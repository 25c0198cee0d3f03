// The dashboard's entry point: sign-in, navigation between the views, shared state.

import * as api from "./api.js";
import { DatasetsView } from "./datasets.js";
import { fill } from "./dom.js";
import { JobsView, JobTracker } from "./jobs.js";
import { ModelsView } from "./models.js";
import { RobotsView } from "./robots.js";
import { TrajectoriesView } from "./trajectories.js";

const VIEWS = ["robots", "datasets", "models", "jobs", "trajectories"];
const $ = (id) => document.getElementById(id);

/** What every view shares: notifications, job tracking, cached lists, events. */
class Context {
  constructor() {
    this.listeners = new Map();
    this.robotList = null;
    this.tracker = new JobTracker($("activity"), (text, kind) => this.notify(text, kind));
  }

  /** A notice in the corner: gone after ``ms`` (errors stay longer), when dismissed, or when
   * another section opens, so that it never lingers over a plot. */
  notify(text, kind = "info", ms = null) {
    const status = $("status");
    fill(status);
    const close = document.createElement("button");
    close.type = "button";
    close.className = "small secondary dismiss";
    close.setAttribute("aria-label", "Dismiss");
    close.textContent = "×";
    close.addEventListener("click", () => this.clearNotice());
    const line = document.createElement("p");
    line.className = `notice ${kind}`;
    line.append(document.createTextNode(text), close);
    status.append(line);
    clearTimeout(this.noticeTimer);
    this.noticeTimer = setTimeout(() => this.clearNotice(),
      ms ?? (kind === "error" ? 15000 : 6000));
  }

  clearNotice() {
    clearTimeout(this.noticeTimer);
    fill($("status"));
  }

  track(jobId, label, onDone) {
    this.tracker.track(jobId, label, onDone);
  }

  /** The team's robots (latest revision of each name), cached until ``fresh``. */
  async robots(fresh = false) {
    if (fresh || this.robotList === null) {
      this.robotList = await api.listAll("/robots");
    }
    return this.robotList;
  }

  /** Fill every robot <select> of ``root``, keeping its choice when still there. */
  async fillRobotSelects(root) {
    const robots = await this.robots();
    for (const select of root.querySelectorAll("select[data-robot-select]")) {
      const previous = select.value;
      fill(select, ...robots.map((robot) => {
        const option = document.createElement("option");
        option.value = robot.name;
        option.textContent = `${robot.name} (rev. ${robot.revision}, ${robot.anchors.length} cables)`;
        return option;
      }));
      if (robots.some((robot) => robot.name === previous)) select.value = previous;
    }
  }

  on(event, listener) {
    if (!this.listeners.has(event)) this.listeners.set(event, []);
    this.listeners.get(event).push(listener);
  }

  emit(event, detail) {
    if (event === "robots-changed") this.robotList = null;
    for (const listener of this.listeners.get(event) || []) listener(detail);
  }
}

const ctx = new Context();
const views = {};
let current = null;

function showView(name, argument = null) {
  if (!VIEWS.includes(name)) name = "robots";
  if (current && current !== name) {
    views[current].hide?.();
    ctx.clearNotice();
  }
  current = name;
  for (const view of VIEWS) $(`view-${view}`).hidden = view !== name;
  for (const link of document.querySelectorAll("#nav a")) {
    if (link.dataset.view === name) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
  views[name].show(argument);
}

function focusView(name) {
  const heading = document.querySelector(`#view-${name} h1`);
  if (heading) {
    heading.setAttribute("tabindex", "-1");
    heading.focus();
  }
}

/** ``#jobs/<id>``: a section and what to show in it. */
function route() {
  if (!api.getToken()) return;
  const [name, ...rest] = window.location.hash.slice(1).split("/");
  showView(name, rest.length ? decodeURIComponent(rest.join("/")) : null);
}

async function signIn(token) {
  api.setToken(token);
  let me;
  try {
    me = await api.get("/me");
  } catch (error) {
    api.clearToken();
    throw error;
  }
  $("who-text").textContent = `team ${me.team} · ${me.scope}`;
  ctx.scope = me.scope;
  $("signin").hidden = true;
  $("nav").hidden = false;
  $("who").hidden = false;
  route();
}

function signOut() {
  api.clearToken();
  ctx.tracker.reset();
  ctx.robotList = null;
  if (current) views[current].hide?.();
  current = null;
  for (const view of VIEWS) $(`view-${view}`).hidden = true;
  $("nav").hidden = true;
  $("who").hidden = true;
  $("signin").hidden = false;
  $("token").value = "";
  $("token").focus();
}

function start() {
  views.robots = new RobotsView($("view-robots"), ctx);
  views.datasets = new DatasetsView($("view-datasets"), ctx);
  views.models = new ModelsView($("view-models"), ctx);
  views.jobs = new JobsView($("view-jobs"), ctx);
  views.trajectories = new TrajectoriesView($("view-trajectories"), ctx);

  $("signin-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const token = $("token").value.trim();
    const message = $("signin-error");
    message.textContent = "";
    if (!token) {
      message.textContent = "Enter a token.";
      return;
    }
    try {
      await signIn(token);
    } catch (error) {
      message.textContent = error.status === 401 ? "That token is not valid." : error.message;
    }
  });
  $("sign-out").addEventListener("click", signOut);
  window.addEventListener("hashchange", () => {
    route();
    if (current) focusView(current);
  });
  window.addEventListener("cdpr:unauthenticated", () => {
    if (api.getToken()) {
      signOut();
      $("signin-error").textContent = "Your session ended: sign in again.";
    }
  });
  const saved = api.getToken();
  if (saved) signIn(saved).catch(() => signOut());
  else $("token").focus();
}

start();

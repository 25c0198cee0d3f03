// The public HTTP API, with the signed-in token on every request.

const TOKEN_KEY = "cdpr-sag.token";
export const BASE = "/api/v1";

export function getToken() {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function setToken(token) {
  sessionStorage.setItem(TOKEN_KEY, token);
}

export function clearToken() {
  sessionStorage.removeItem(TOKEN_KEY);
}

/** An answer that was not 2xx; ``problem`` is the RFC 9457 body when there is one. */
export class ApiError extends Error {
  constructor(status, problem) {
    super(describeProblem(status, problem));
    this.status = status;
    this.problem = problem;
  }
}

function describeProblem(status, problem) {
  if (!problem || typeof problem !== "object") return `HTTP ${status}`;
  let text = problem.title || `HTTP ${status}`;
  if (problem.detail) text += `: ${problem.detail}`;
  if (Array.isArray(problem.errors) && problem.errors.length) {
    text += ` (${problem.errors.map((e) => `${e.field}: ${e.message}`).join("; ")})`;
  }
  return text;
}

function url(path, query) {
  const target = new URL(BASE + path, window.location.origin);
  for (const [key, value] of Object.entries(query || {})) {
    if (value !== null && value !== undefined && value !== "") {
      target.searchParams.set(key, String(value));
    }
  }
  return target;
}

async function send(method, path, { body, query } = {}) {
  const headers = { Accept: "application/json, application/problem+json, */*" };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const response = await fetch(url(path, query), {
    method, headers, body: body === undefined ? undefined : JSON.stringify(body),
    cache: "no-store",
  });
  if (!response.ok) {
    let problem = null;
    try {
      problem = await response.json();
    } catch {
      problem = null;
    }
    if (response.status === 401) {
      window.dispatchEvent(new CustomEvent("cdpr:unauthenticated"));
    }
    throw new ApiError(response.status, problem);
  }
  return response;
}

export async function get(path, query) {
  return (await send("GET", path, { query })).json();
}

export async function post(path, body, query) {
  return (await send("POST", path, { body, query })).json();
}

export async function put(path, body) {
  return (await send("PUT", path, { body })).json();
}

/** DELETE; the answer's JSON, or null when it has no body (204). */
export async function del(path, query) {
  const response = await send("DELETE", path, { query });
  const text = await response.text();
  return text ? JSON.parse(text) : null;
}

/** A binary answer (PNG plot, export) as a Blob. */
export async function blob(method, path, { body, query } = {}) {
  return (await send(method, path, { body, query })).blob();
}

/** The file name a Content-Disposition header gives, else ``fallback``. */
export async function download(path, query, fallback) {
  const response = await send("GET", path, { query });
  const disposition = response.headers.get("Content-Disposition") || "";
  const match = /filename\*?=(?:UTF-8'')?"?([^";]+)"?/i.exec(disposition);
  const name = match ? decodeURIComponent(match[1]) : fallback;
  const link = document.createElement("a");
  const objectUrl = URL.createObjectURL(await response.blob());
  link.href = objectUrl;
  link.download = name;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(objectUrl), 10_000);
  return name;
}

/** Every item of a paged listing ({items, total, limit, offset}), up to ``max``. */
export async function listAll(path, query = {}, max = 1000) {
  const items = [];
  const limit = 100;
  for (let offset = 0; offset < max; offset += limit) {
    const page = await get(path, { ...query, limit, offset });
    const pageItems = Array.isArray(page) ? page : page.items || [];
    items.push(...pageItems);
    if (Array.isArray(page) || pageItems.length < limit || items.length >= (page.total ?? 0)) {
      break;
    }
  }
  return items;
}

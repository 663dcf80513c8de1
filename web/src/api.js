// REST calls to datcos-server, and the write token: asked once, kept for the
// browser session (sessionStorage), forgotten when the server refuses it.

const TOKEN_KEY = 'datcos-token';

/** An answer of the API that was not 2xx, with the server's message and field. */
export class ApiError extends Error {
  constructor(status, body) {
    super(body?.error ?? `HTTP ${status}`);
    this.status = status;
    this.field = body?.field ?? null;
  }
}

async function call(method, path, body, token) {
  const headers = {};
  if (body !== undefined) headers['content-type'] = 'application/json';
  if (token) headers.authorization = `Bearer ${token}`;
  const response = await fetch(path, {
    method,
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  const text = await response.text();
  let parsed = null;
  try {
    parsed = text ? JSON.parse(text) : null;
  } catch {
    parsed = { error: text };
  }
  if (!response.ok) throw new ApiError(response.status, parsed);
  return parsed;
}

export const get = (path) => call('GET', path);

/** A request that needs no token (a read that takes a body). */
export const post = (path, body) => call('POST', path, body);

/** Asks for the token in the page's dialog; null if the user cancels. */
function askToken() {
  const dialog = document.getElementById('token-dialog');
  const input = document.getElementById('token-input');
  input.value = '';
  return new Promise((resolve) => {
    const done = (value) => {
      dialog.close();
      resolve(value);
    };
    document.getElementById('token-form').onsubmit = (e) => {
      e.preventDefault();
      done(input.value.trim() || null);
    };
    document.getElementById('token-cancel').onclick = () => done(null);
    dialog.showModal();
    input.focus();
  });
}

/** A write with the session's token, asking for it first if needed. */
export async function write(method, path, body) {
  let token = sessionStorage.getItem(TOKEN_KEY);
  if (!token) {
    token = await askToken();
    if (!token) throw new ApiError(401, { error: 'no token given', field: 'authorization' });
    sessionStorage.setItem(TOKEN_KEY, token);
  }
  try {
    return await call(method, path, body, token);
  } catch (e) {
    if (e instanceof ApiError && e.status === 401) sessionStorage.removeItem(TOKEN_KEY);
    throw e;
  }
}

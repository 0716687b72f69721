// Access control (docs/security.md): when the server wants an API key (a 401, or
// health's auth.required), the dashboard asks for it once per browser session, keeps
// it in sessionStorage, sends it as "Authorization: Bearer" on the API's fetches and
// as the WebSocket's first message, hello (js/connection.js).

const STORE = 'tvsim.key';
let asking = null;

export const authKey = () => sessionStorage.getItem(STORE) || '';
export const forgetKey = () => sessionStorage.removeItem(STORE);

// A small modal dialog; resolves with the key typed (and stored), or '' when cancelled.
export function askKey(reason) {
  if (asking) return asking;
  asking = new Promise((resolve) => {
    const dlg = document.createElement('dialog');
    dlg.id = 'auth-dialog';
    dlg.innerHTML = '<form method="dialog"><h2>API key</h2><p id="auth-why"></p>' +
      '<label>Key <input id="auth-key" type="password" autocomplete="off" spellcheck="false" size="52"></label>' +
      '<p><button id="auth-ok" value="ok">Use key</button> <button id="auth-cancel" value="cancel">Cancel</button></p></form>';
    dlg.querySelector('#auth-why').textContent = reason;
    document.body.append(dlg);
    dlg.addEventListener('close', () => {
      const key = dlg.returnValue === 'ok' ? dlg.querySelector('#auth-key').value.trim() : '';
      if (key) sessionStorage.setItem(STORE, key);
      dlg.remove();
      asking = null;
      resolve(key);
    });
    dlg.showModal();
  });
  return asking;
}

const isApi = (url) => {
  const u = new URL(url, location.href);
  return u.origin === location.origin && (u.pathname.startsWith('/api/') || u.pathname === '/metrics');
};

const withKey = (init) => {
  const key = authKey();
  if (!key) return init;
  const headers = new Headers((init && init.headers) || undefined);
  headers.set('authorization', `Bearer ${key}`);
  return { ...init, headers };
};

// Every fetch of the page goes through here: the views need no change of their own.
export function installAuth() {
  const plain = window.fetch.bind(window);
  window.fetch = async (input, init) => {
    const url = typeof input === 'string' || input instanceof URL ? String(input) : input.url;
    if (!isApi(url) || url.endsWith('/api/v1/health')) return plain(input, init);
    let r = await plain(input, withKey(init));
    if (r.status === 401) {
      forgetKey();
      const key = await askKey('This server needs an API key (made with `tvsim keys add NAME`).');
      if (key) r = await plain(input, withKey(init));
    }
    return r;
  };
}

export async function initAuth() {
  installAuth();
  try {
    const r = await fetch('/api/v1/health');
    const health = await r.json();
    if (health.auth && health.auth.required && !authKey()) {
      await askKey('This server needs an API key (made with `tvsim keys add NAME`); it is kept for this browser session only.');
    }
  } catch { /* an unreachable server shows in the connection status */ }
}

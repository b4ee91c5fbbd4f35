// The page's API key, for a server started with API keys (QUAYPLAN_API_KEYS or --api-keys-file).
// The page itself is served open. When an API call answers 401 (no key) or 403 (a wrong key),
// this asks for the key once, keeps it in sessionStorage (this tab only, gone when it closes),
// and repeats the call with `Authorization: Bearer <key>`. Loaded before app.js; app.js needs no
// change. Browsers cannot add a header to EventSource, so once a key is in use the page follows
// jobs by polling (app.js's fallback), and links into /v1/ are fetched with the key and handed
// over as blob: URLs. A server without keys never answers 401, and nothing here does anything.
(function () {
  "use strict";
  const STORE = "quayplan.apiKey";
  const realFetch = window.fetch.bind(window);
  let asking = null;

  function key() {
    try {
      return window.sessionStorage.getItem(STORE) || "";
    } catch (_) {
      return "";
    }
  }

  function setKey(k) {
    try {
      if (k) window.sessionStorage.setItem(STORE, k);
      else window.sessionStorage.removeItem(STORE);
    } catch (_) {
      /* storage disabled: the key lives as long as the prompt's answer */
    }
    if (k) disableEventSource();
  }

  function disableEventSource() {
    try {
      window.EventSource = undefined;
    } catch (_) {
      /* not writable: the stream then fails and app.js falls back to polling */
    }
  }

  function isApi(url) {
    try {
      const u = new URL(url, window.location.href);
      return u.origin === window.location.origin && (u.pathname === "/metrics" || u.pathname.startsWith("/v1/"));
    } catch (_) {
      return false;
    }
  }

  function ask(wrong) {
    if (!asking) {
      asking = Promise.resolve().then(() => {
        const msg = wrong
          ? "The service refused this API key. Enter another one:"
          : "This service needs an API key. Enter it (it stays in this tab only):";
        const k = (window.prompt(msg, "") || "").trim();
        setKey(k);
        asking = null;
        return k;
      });
    }
    return asking;
  }

  function withKey(init, k) {
    const headers = new Headers((init && init.headers) || {});
    if (k) headers.set("Authorization", "Bearer " + k);
    return Object.assign({}, init || {}, { headers });
  }

  async function authFetch(input, init) {
    // app.js passes strings; a Request object keeps its own headers and passes through.
    const url = typeof input === "string" || input instanceof URL ? String(input) : null;
    if (!url || !isApi(url)) {
      return realFetch(input, init);
    }
    const res = await realFetch(input, withKey(init, key()));
    if (res.status !== 401 && res.status !== 403) return res;
    const k = await ask(res.status === 403);
    if (!k) return res;
    return realFetch(input, withKey(init, k));
  }

  window.fetch = authFetch;
  if (key()) disableEventSource();

  // Links into the API (the CSV download, "open the plot") cannot carry the header either.
  document.addEventListener(
    "click",
    async (ev) => {
      const a = ev.target && ev.target.closest ? ev.target.closest("a[href]") : null;
      if (!a || !key() || !isApi(a.href)) return;
      ev.preventDefault();
      const res = await authFetch(a.href, {});
      if (!res.ok) return;
      const url = URL.createObjectURL(await res.blob());
      if (a.hasAttribute("download")) {
        const tmp = document.createElement("a");
        tmp.href = url;
        tmp.download = a.getAttribute("download") || "";
        document.body.appendChild(tmp);
        tmp.click();
        tmp.remove();
      } else {
        window.open(url, "_blank", "noopener");
      }
      setTimeout(() => URL.revokeObjectURL(url), 60000);
    },
    true,
  );
})();

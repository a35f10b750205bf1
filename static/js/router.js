// The URL holds what a link or a reload restores: `#/<view>?key=value&...`.
// Each view declares its own keys (a view module's urlKeys); the controller
// holds the shared ones (the run, the compared runs, the table's filter and
// sort). Values keep `:` and `,` readable.
export class Router {
  constructor(views, fallback) {
    this.views = views; // names
    this.fallback = fallback;
  }

  read() {
    const m = location.hash.match(/^#\/([\w-]+)(?:\?(.*))?$/);
    const view = m && this.views.includes(m[1]) ? m[1] : this.fallback;
    const params = Object.fromEntries(new URLSearchParams(m?.[2] || ''));
    return { view, params };
  }

  href(view, params) {
    const q = Object.entries(params)
      .filter(([, v]) => v != null && v !== '' && !(Array.isArray(v) && !v.length))
      .map(
        ([k, v]) =>
          `${k}=${encodeURIComponent(Array.isArray(v) ? v.join(',') : v)
            .replace(/%3A/gi, ':')
            .replace(/%2C/gi, ',')}`,
      )
      .join('&');
    return `#/${view}${q ? `?${q}` : ''}`;
  }

  // push: a new entry (another view or run), so Back returns; else replace.
  write(view, params, push = false) {
    const href = this.href(view, params);
    if (href === location.hash) return;
    history[push ? 'pushState' : 'replaceState'](null, '', href);
  }

  onChange(fn) {
    window.addEventListener('popstate', fn);
    window.addEventListener('hashchange', fn);
  }
}

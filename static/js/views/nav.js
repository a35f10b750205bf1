// The header: the links to the views (their URLs kept current by the
// controller) and the server's status.
export function navView(root) {
  const links = Object.fromEntries([...root.querySelectorAll('a[data-view]')].map((a) => [a.dataset.view, a]));
  return { links, count: root.querySelector('#compare-count'), status: root.querySelector('#server-status') };
}

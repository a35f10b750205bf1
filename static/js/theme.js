// Colours for the canvases, light or dark as the system asks
// (prefers-color-scheme). Lines use the Okabe–Ito palette, which stays
// distinguishable under the common colour-vision deficiencies; the states also
// differ in dash pattern, so x, n and o are told apart without colour too.
const OKABE = {
  orange: '#E69F00',
  sky: '#56B4E9',
  green: '#009E73',
  yellow: '#F0E442',
  blue: '#0072B2',
  vermillion: '#D55E00',
  purple: '#CC79A7',
};

const LIGHT = {
  dark: false,
  bg: '#ffffff',
  ink: '#1f2937',
  muted: '#4b5563',
  grid: 'rgba(0,0,0,.08)',
  band: 'rgba(100,116,139,.12)',
  // The floor under n (a line) and where it binds (a vermillion tint, apart from the grey after-horizon band).
  floor: '#1f2937',
  floorBand: 'rgba(213,94,0,.16)',
  floorEdge: 'rgba(213,94,0,.75)',
  x: OKABE.blue,
  n: OKABE.green,
  o: OKABE.orange,
  u: OKABE.vermillion,
  phi: OKABE.purple,
  after: '#333333',
  fixed: '#000000',
  // One colour per run when runs are compared (then a panel holds one variable).
  runs: [OKABE.blue, OKABE.orange, OKABE.green, OKABE.vermillion, OKABE.purple, OKABE.sky, '#000000', '#8a7a00'],
};
const DARK = {
  ...LIGHT,
  dark: true,
  bg: '#161b22',
  ink: '#e6edf3',
  muted: '#a9b4c0',
  grid: 'rgba(255,255,255,.10)',
  band: 'rgba(148,163,184,.16)',
  floor: '#e6edf3',
  floorBand: 'rgba(230,120,40,.24)',
  floorEdge: 'rgba(240,140,60,.85)',
  x: OKABE.sky,
  after: '#d0d7de',
  fixed: '#ffffff',
  runs: [OKABE.sky, OKABE.orange, OKABE.green, OKABE.vermillion, OKABE.purple, OKABE.yellow, '#ffffff', OKABE.blue],
};

// Dash patterns (CSS px) of the states, and of a second line of the same colour.
export const DASH = { x: undefined, n: [9, 4], o: [2, 3], after: [5, 3], floor: [12, 3, 2, 3] };

const query = typeof matchMedia === 'function' ? matchMedia('(prefers-color-scheme: dark)') : null;

export const theme = (forceLight = false) => (query?.matches && !forceLight ? DARK : LIGHT);

export function onThemeChange(fn) {
  query?.addEventListener('change', fn);
}

export const runColor = (t, i) => t.runs[i % t.runs.length];

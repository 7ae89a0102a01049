// Dashboard entry: tabs, token, connection state, REST snapshot plus live updates into one store.
import 'uplot/dist/uPlot.min.css';
import './style.css';
import { api, setToken, takeTokenFromUrl, token } from './api.js';
import { CalibrationView } from './calibration-view.js';
import { LIVE_RATE_HZ, LiveConnection } from './live.js';
import { LiveView } from './live-view.js';
import { Store } from './store.js';
import { TestsView } from './tests-view.js';
import { notify, operatorAction } from './ui.js';

const HISTORY_SECONDS = 120;  // the strip chart starts filled: the last two minutes from the store

takeTokenFromUrl();
const store = new Store();
window.ramsStore = store;  // for the browser tests and for a look from the console
const views = {
  live: new LiveView(document.getElementById('view-live'), store),
  calibration: new CalibrationView(document.getElementById('view-calibration'), store),
  tests: new TestsView(document.getElementById('view-tests'), store),
};

function showView(name, focus = false) {
  for (const key of Object.keys(views)) {
    const tab = document.getElementById(`tab-${key}`);
    tab.setAttribute('aria-selected', String(key === name));
    tab.tabIndex = key === name ? 0 : -1;
    document.getElementById(`view-${key}`).hidden = key !== name;
  }
  if (focus) document.getElementById(`tab-${name}`).focus();
  if (name === 'tests') views.tests.refresh();
  if (location.hash !== `#${name}`) history.replaceState(null, '', `#${name}`);
}

const tabNames = Object.keys(views);
for (const name of tabNames) {
  const tab = document.getElementById(`tab-${name}`);
  tab.addEventListener('click', () => showView(name));
  tab.addEventListener('keydown', (event) => {
    const step = { ArrowRight: 1, ArrowLeft: -1 }[event.key];
    if (!step) return;
    const next = tabNames[(tabNames.indexOf(name) + step + tabNames.length) % tabNames.length];
    showView(next, true);
  });
}
showView(tabNames.includes(location.hash.slice(1)) ? location.hash.slice(1) : 'live');

const pill = document.getElementById('connection');
let pillTimer;
function showConnection(state) {
  clearInterval(pillTimer);
  pill.dataset.state = state.state;
  store.serverOnline = state.state === 'connected';
  if (state.state === 'connected') pill.textContent = 'Live: connected';
  else if (state.state === 'connecting') pill.textContent = state.attempt ? 'Reconnecting…' : 'Connecting…';
  else {
    const tick = () => {
      const seconds = Math.max(0, Math.ceil((state.retryAt - Date.now()) / 1000));
      pill.textContent = `Offline (${state.reason}): retry in ${seconds} s`;
    };
    tick();
    pillTimer = setInterval(tick, 250);
  }
}

async function loadDevices() {
  await operatorAction(async () => {
    const answer = await api.devices();
    for (const device of answer.devices ?? []) store.applyRest(device);
    // The list has no calibration; the detail has the last one (axis quality on the cards).
    await Promise.all((answer.devices ?? []).map(async (device) => {
      store.applyRest(await api.device(device.serial), { snapshot: true });
      store.applyHistory(device.serial, await api.recent(device.serial, HISTORY_SECONDS, 4 * HISTORY_SECONDS * LIVE_RATE_HZ));
    }));
  });
}

// The zero, the proposal and the positive direction are in the device's REST entry; the live socket only says that
// something changed (a hello gives a device_update, a command ends, a calibration result comes): fetch it again.
const refreshTimers = new Map();
function refreshSoon(serial) {
  if (typeof serial !== 'string' || refreshTimers.has(serial)) return;
  refreshTimers.set(serial, setTimeout(async () => {
    refreshTimers.delete(serial);
    try { store.applyRest(await api.device(serial)); } catch { /* the next change or reconnect fetches it again */ }
  }, 500));
}

const connection = new LiveConnection({
  onMessage: (message) => {
    store.applyLive(message);
    if (['device_update', 'calibration_result', 'command_update'].includes(message.type)) refreshSoon(message.device);
  },
  onState: showConnection,
  onOpen: loadDevices,
});
connection.connect();

const dialog = document.getElementById('token-dialog');
const tokenButton = document.getElementById('token-button');
function showTokenState() {
  tokenButton.textContent = token() ? 'Token set' : 'Token';
  tokenButton.title = token() ? 'An API token is stored in this browser' : 'Viewing without a token';
}
showTokenState();
tokenButton.addEventListener('click', () => {
  document.getElementById('token-input').value = token();
  dialog.showModal();
});
dialog.addEventListener('close', () => {
  if (dialog.returnValue === 'save') setToken(document.getElementById('token-input').value.trim());
  else if (dialog.returnValue === 'clear') setToken('');
  else return;
  showTokenState();
  notify(token() ? 'Token saved in this browser.' : 'Token forgotten.', 'ok');
  connection.restart();
});

document.getElementById('timezone').textContent =
  `Times in ${Intl.DateTimeFormat().resolvedOptions().timeZone} · angles in degrees, θ about the calibrated hinge axis`;

// Dashboard entry: tabs, token, connection state, REST snapshot plus live updates into one store.
import 'uplot/dist/uPlot.min.css';
import './style.css';
import { api, setToken, takeTokenFromUrl, token } from './api.js';
import { CalibrationView } from './calibration-view.js';
import { EventFeed, EventsView } from './events-view.js';
import { isOpenAlarm } from './limits.js';
import { LiveConnection } from './live.js';
import { LiveView } from './live-view.js';
import { Store } from './store.js';
import { TestsView } from './tests-view.js';
import { notify, operatorAction } from './ui.js';

takeTokenFromUrl();
const store = new Store();
window.ramsStore = store;  // for the browser tests and for a look from the console
const feed = new EventFeed();
// A marker on a chart opens its event in the Events view.
const openEvent = (marker) => { showView('events'); views.events.show(marker.id); };
const views = {
  live: new LiveView(document.getElementById('view-live'), store, feed, openEvent),
  calibration: new CalibrationView(document.getElementById('view-calibration'), store),
  tests: new TestsView(document.getElementById('view-tests'), store, feed, openEvent),
  events: new EventsView(document.getElementById('view-events'), store, feed),
};
window.ramsViews = views;  // the browser tests read the charts' scales

function showView(name, focus = false) {
  for (const key of Object.keys(views)) {
    const tab = document.getElementById(`tab-${key}`);
    tab.setAttribute('aria-selected', String(key === name));
    tab.tabIndex = key === name ? 0 : -1;
    document.getElementById(`view-${key}`).hidden = key !== name;
  }
  if (focus) document.getElementById(`tab-${name}`).focus();
  if (name === 'tests') views.tests.refresh();
  if (name === 'events') views.events.render();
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
  views.live.setEmptyText(state.state === 'offline' ? `Not connected to the server (${state.reason}).` : null);
  // The same token will be refused again: stop retrying and say what can be done instead.
  if (state.state === 'offline' && state.reason === 'token refused') {
    connection.stop();
    showAuthProblem();
    pill.textContent = 'Offline: token refused';
    return;
  }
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
      await views.live.fill(device.serial);
      store.setLimits(device.serial, (await api.limits(device.serial)).limits);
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
  onOpen: () => { hideAuthProblem(); feed.start(); return loadDevices(); },
});
connection.connect();

// Alarms not acknowledged yet: a counter in the header that opens them in the Events view.
const alarmButton = document.getElementById('alarm-count');
feed.listeners.add(() => {
  const open = feed.events.filter(isOpenAlarm).length;
  alarmButton.hidden = open === 0;
  alarmButton.textContent = `Alarms: ${open}`;
});
alarmButton.addEventListener('click', () => { showView('events'); views.events.showOpenAlarms(); });

// A refused token is said in words; "continue as viewer" only when the server lets anyone watch.
const authProblem = document.getElementById('auth-problem');
const viewerButton = document.getElementById('auth-viewer');
async function showAuthProblem() {
  let anonymous = false;
  try { anonymous = (await fetch('api/v1/devices', { signal: AbortSignal.timeout(3000) })).ok; } catch { /* unreachable: no */ }
  document.getElementById('auth-problem-text').textContent = 'The server refused the token stored in this browser (unknown, revoked or mistyped). '
    + (anonymous ? 'You can watch without it, or enter another token.' : 'This server shows nothing without a valid token: enter another one.');
  viewerButton.hidden = !anonymous;
  authProblem.hidden = false;
}
function hideAuthProblem() { authProblem.hidden = true; }
viewerButton.addEventListener('click', () => { setToken(''); showTokenState(); hideAuthProblem(); connection.restart(); });
document.getElementById('auth-token').addEventListener('click', () => document.getElementById('token-button').click());

// Light theme for reports and bright hangars; printing always uses it. The charts take their colours when built.
const themeButton = document.getElementById('theme-button');
function applyTheme(light) {
  document.documentElement.dataset.theme = light ? 'light' : 'dark';
  themeButton.setAttribute('aria-pressed', String(light));
  themeButton.textContent = light ? 'Dark' : 'Light';
  // The axes read their colours when drawn (chart-kit), so a redraw is enough.
  views.live.plot?.redraw(false);
  views.tests.plot?.redraw(false);
}
applyTheme(localStorage.getItem('rams.theme') === 'light');
themeButton.addEventListener('click', () => {
  const light = document.documentElement.dataset.theme !== 'light';
  localStorage.setItem('rams.theme', light ? 'light' : 'dark');
  applyTheme(light);
});
let printedDark = false;
addEventListener('beforeprint', () => { printedDark = document.documentElement.dataset.theme !== 'light'; if (printedDark) applyTheme(true); });
addEventListener('afterprint', () => { if (printedDark) applyTheme(false); });

const dialog = document.getElementById('token-dialog');
const tokenButton = document.getElementById('token-button');
function showTokenState() {
  tokenButton.textContent = token() ? 'Token set' : 'Token';
  tokenButton.title = token() ? 'An API token is stored in this browser' : 'Viewing without a token';
}
showTokenState();
// The dialog says what the stored token may do (GET /session): its name and role, or that it is refused.
async function showTokenRole() {
  const line = document.getElementById('token-role');
  line.textContent = 'Checking the stored token…';
  try {
    const who = await api.session();
    line.textContent = token() ? `Stored token: “${who.name}”, role ${who.role}.` : `No token: watching as ${who.role}.`;
  } catch (error) {
    line.textContent = error.status === 401 ? (token() ? 'The stored token is refused by the server.' : 'This server needs a token even to watch.')
      : `Cannot check the token: ${error.message}`;
  }
}
tokenButton.addEventListener('click', () => {
  document.getElementById('token-input').value = token();
  dialog.showModal();
  showTokenRole();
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
  `Times in ${Intl.DateTimeFormat().resolvedOptions().timeZone}, charts and their read-out in UTC · angles in degrees, θ about the calibrated hinge axis`;

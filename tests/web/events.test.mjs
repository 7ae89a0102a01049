// Events on the timeline and in the Events view: a stored test's start, stop and calibration are markers on its
// chart, a marker opens its event, the view filters by kind and device. And a refused token is said in words,
// with "continue as viewer" only when the server lets anyone watch.
import { artifact, check, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

const SERIAL = 'RAMS-SIM-0001';

await run('events', async () => {
  const chain = await startChain({ simArgs: ['--speed', '4', '--hold', '1.5'] });
  await waitFor('device known to the server', async () => (await rest(chain, '/devices')).devices?.length);
  const test = await rest(chain, '/tests', { method: 'POST', body: JSON.stringify({ name: 'aileron sweep', surfaces: [{ device: SERIAL, surface: 'left aileron' }] }) });
  const command = await rest(chain, `/devices/${SERIAL}/commands/calibrate`, { method: 'POST', body: '{}' });
  await waitFor('calibration done (REST)', async () => (await rest(chain, `/commands/${command.id}`)).state === 'done', 30000, 300);
  await rest(chain, `/tests/${test.id}/stop`, { method: 'POST', body: '{}' });
  const events = (await rest(chain, '/events')).events;
  const proposed = events.find((e) => e.kind === 'calibration_proposed');
  check(proposed, 'the server stored the calibration as an event');

  const { browser, page } = await openBrowser();
  await page.goto(`${chain.base}/#token=${chain.operatorToken}`);
  await page.getByRole('tab', { name: 'Tests' }).click();
  await page.locator('#test-table tr', { hasText: 'aileron sweep' }).getByRole('button', { name: 'Open' }).click();
  const markers = page.locator('#history-chart [data-testid=markers] button');
  await waitFor('markers on the stored test', async () => (await markers.count()) >= 3, 10000, 100);
  const titles = await markers.evaluateAll((nodes) => nodes.map((n) => n.title));
  check(titles.some((t) => t.startsWith('Test started')) && titles.some((t) => t.startsWith('Test stopped')), 'test start and stop marked');
  const calibration = page.locator(`#history-chart button[data-event-id="${proposed.id}"]`);
  check((await calibration.getAttribute('title')).startsWith(`Calibration proposed · ${SERIAL} · `), 'the calibration marker says what it is');
  // The marker sits at the event's time on the plot.
  const at = await page.evaluate((t) => window.ramsViews.tests.plot.valToPos(t, 'x'), proposed.t_ns / 1e9);
  const over = await page.locator('#history-chart .u-over').boundingBox();
  const mark = await calibration.boundingBox();
  check(Math.abs(mark.x + mark.width / 2 - (over.x + at)) < 2, 'marker at the event time');
  await page.locator('#test-detail').scrollIntoViewIfNeeded();
  await page.screenshot({ path: artifact('events-markers.png') });

  await calibration.click();
  await page.locator('#view-events').waitFor();
  const row = page.locator(`#events-table tr[data-event-id="${proposed.id}"]`);
  check(await row.evaluate((n) => n.classList.contains('highlight')), 'clicking the marker opens its event');
  check((await row.textContent()).includes('Calibration proposed'), 'the event in words');
  await page.selectOption('#events-kind', 'link_up');
  await waitFor('kind filter', async () => (await page.locator('#events-table tbody tr').allTextContents()).every((t) => t.includes('Link up') || t.includes('No events')), 3000, 100);
  await page.selectOption('#events-kind', '');
  await page.selectOption('#events-device', SERIAL);
  check((await page.locator('#events-table tbody tr').count()) >= 2, 'device filter keeps the device\'s events');
  await page.screenshot({ path: artifact('events-view.png') });

  // The token dialog says which role the stored token has.
  await page.click('#token-button');
  await waitFor('the dialog names the role', async () => (await page.locator('#token-role').textContent()) === 'Stored token: “op-test”, role operator.', 5000, 100);
  await page.keyboard.press('Escape');

  // A refused token: said so, no retry loop, and "continue as viewer" (this server lets anyone watch).
  const context = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  const wrong = await context.newPage();
  await wrong.goto(`${chain.base}/#token=rams_${'0'.repeat(48)}`);
  const problem = wrong.locator('#auth-problem');
  await problem.waitFor({ state: 'visible' });
  check((await problem.textContent()).includes('refused the token'), 'the refusal in words');
  check(!(await wrong.locator('#live-empty').textContent()).includes('No device has reported'), 'no "no device" claim while refused');
  await wrong.screenshot({ path: artifact('token-refused.png') });
  await wrong.getByRole('button', { name: 'Continue as viewer' }).click();
  await wrong.locator(`.card[data-serial="${SERIAL}"]`).waitFor();
  check(await problem.isHidden(), 'as a viewer the notice goes');
  check(await wrong.evaluate(() => localStorage.getItem('rams.token')) === null, 'the refused token is forgotten');
  await wrong.click('#token-button');
  await waitFor('as a viewer the dialog says so', async () => (await wrong.locator('#token-role').textContent()) === 'No token: watching as viewer.', 5000, 100);

  // The same refusal on a server that shows nothing without a token: no "continue as viewer" then.
  const restart = await chain.restartServer();
  await restart({ anonymous: false });
  const closedContext = await browser.newContext({ viewport: { width: 1280, height: 900 } });
  const closed = await closedContext.newPage();
  await closed.goto(`${chain.base}/#token=rams_${'0'.repeat(48)}`);
  const closedProblem = closed.locator('#auth-problem');
  await closedProblem.waitFor({ state: 'visible' });
  const closedText = await closedProblem.textContent();
  check(closedText.includes('refused the token') && closedText.includes('shows nothing without a valid token'),
    `the refusal says a token is needed (${closedText.slice(0, 60)}…)`);
  check(await closed.getByRole('button', { name: 'Continue as viewer' }).isHidden(), 'no "continue as viewer" without anonymous viewing');
  check(!(await closed.locator('#live-empty').textContent()).includes('No device has reported'), 'no "no device" claim while refused');
  check(!page.errors && !wrong.errors && !closed.errors, 'no page errors');
});

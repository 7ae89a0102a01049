// Connection loss is shown and recovers by itself: kill -9 the server, start it again on the same port.
import { artifact, check, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

await run('reconnect', async () => {
  const chain = await startChain({ simArgs: ['--speed', '2'] });
  await waitFor('device known to the server', async () => (await rest(chain, '/devices')).devices?.length);
  const { page } = await openBrowser();
  await page.goto(`${chain.base}/`);
  const pill = page.locator('#connection');
  await page.locator('#connection[data-state="connected"]').waitFor();
  const card = page.locator('.card[data-serial="RAMS-SIM-0001"]');
  await card.waitFor();

  // Without a token the page still shows everything, and a command says in words what is missing.
  await page.getByRole('tab', { name: 'Calibration' }).click();
  await page.locator('.calibration[data-serial="RAMS-SIM-0001"]').getByRole('button', { name: 'Calibrate' }).click();
  await waitFor('anonymous command refused in words', async () => /token/.test(await page.locator('#notice').textContent()));
  check((await rest(chain, '/commands')).commands.length === 0, 'no command reached the server without a token');
  await page.getByRole('tab', { name: 'Live' }).click();

  const startAgain = await chain.restartServer();
  await page.locator('#connection[data-state="offline"]').waitFor({ timeout: 10000 });
  check(/Offline \(server unreachable\): retry in \d+ s/.test(await pill.textContent()), `loss shown (${await pill.textContent()})`);
  await page.waitForTimeout(1500);
  await waitFor('card shows the data getting old', async () => (await card.getAttribute('class')).includes('card-stale'), 10000);
  check(await card.locator('[data-testid=link]').textContent() === 'Server unreachable', 'card says the server is unreachable');
  await page.screenshot({ path: artifact('connection-lost.png') });

  await startAgain();
  await page.locator('#connection[data-state="connected"]').waitFor({ timeout: 20000 });
  check(true, 'live connection back without a reload');
  await waitFor('fresh data after the gateway reconnected', async () => {
    const age = await card.locator('[data-testid=age]').textContent();
    return /data \d+ ms old/.test(age);
  }, 20000);
  await page.screenshot({ path: artifact('connection-recovered.png') });
  check(!page.errors, 'no page errors');
});

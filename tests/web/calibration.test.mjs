// Remote calibration through the UI: positions 1-2-3, hold still, axis and quality, accept; zero with confirmation.
import { artifact, check, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

const SERIAL = 'RAMS-SIM-0001';

await run('calibration', async () => {
  const chain = await startChain({ simArgs: ['--speed', '2', '--hold', '1.5'] });
  await waitFor('device known to the server', async () => (await rest(chain, '/devices')).devices?.length);
  const { page } = await openBrowser();
  await page.goto(`${chain.base}/#token=${chain.operatorToken}`);
  await page.getByRole('tab', { name: 'Calibration' }).click();
  const panel = page.locator(`.calibration[data-serial="${SERIAL}"]`);
  await panel.waitFor();
  // First one that the operator cancels: the panel must leave the running state and say why.
  await panel.getByRole('button', { name: 'Calibrate' }).click();
  const instruction = panel.locator('[data-testid=instruction]');
  await waitFor('calibration running', async () => /Move the surface|Hold still/.test(await instruction.textContent()), 20000, 50);
  await panel.getByRole('button', { name: 'Cancel calibration' }).click();
  await panel.getByRole('button', { name: /Calibrate|Try again/ }).waitFor({ timeout: 15000 });
  const rejection = panel.locator('[data-testid=rejection]');
  check(await rejection.isVisible() && (await rejection.textContent()) === 'The calibration was cancelled.', 'cancel shown in plain words');
  await page.screenshot({ path: artifact('calibration-rejected.png') });
  await panel.getByRole('button', { name: /Calibrate|Try again/ }).click();

  const steps = panel.locator('.step');
  await waitFor('"hold still" shown', async () => /Hold still/.test(await instruction.textContent()), 20000, 50);
  // The device's progress ("hold still") can reach the page before the command's acknowledged state does.
  await waitFor('command phase shown while running', async () => /running on the device/.test(await panel.locator('[data-testid=command-phase]').textContent()), 5000, 50);
  await waitFor('position 1 captured', async () => (await steps.nth(0).getAttribute('data-state')) === 'done', 20000, 50);
  await page.screenshot({ path: artifact('calibration-progress.png') });
  await waitFor('position 2 captured', async () => (await steps.nth(1).getAttribute('data-state')) === 'done', 20000, 50);
  const result = panel.locator('[data-testid=result]');
  await result.waitFor({ state: 'visible', timeout: 30000 });
  const text = await result.textContent();
  check(text.includes('Axis found'), 'axis found');
  check(/Axis v in B\(0\.17\d\d, 0\.98\d\d, -0\.05\d\d\)/.test(text), `axis vector matches the simulated hinge (${text.slice(0, 80)})`);
  check(text.includes('Axis direction 1σ') && text.includes('Positions used3'), 'quality figures shown');
  await page.screenshot({ path: artifact('calibration-result.png') });
  const stored = (await rest(chain, `/devices/${SERIAL}/calibrations`)).calibrations;
  check(stored.length >= 1 && stored[0].ok, 'calibration stored on the server');
  check(await steps.nth(2).getAttribute('data-state') === 'done', 'all three positions shown captured');
  await panel.getByRole('button', { name: 'Accept' }).click();
  check(await result.isHidden(), 'accepted result closes');
  check((await panel.locator('.meta').first().textContent()).includes('0.17'), 'current axis shown after accept');

  await panel.getByRole('button', { name: 'Set zero…' }).click();
  const dialog = page.locator('#confirm-dialog');
  await dialog.waitFor({ state: 'visible' });
  await page.screenshot({ path: artifact('calibration-zero-confirm.png') });
  await dialog.getByRole('button', { name: 'Set zero' }).click();
  await waitFor('zero confirmed by the device', async () => /zeroed/.test(await page.locator('#notice').textContent()), 15000, 100);
  const commands = (await rest(chain, `/commands?device=${SERIAL}`)).commands;
  check(commands.some((c) => c.kind === 'zero' && c.state === 'done'), 'zero command done on the server');

  // A second calibration that the operator discards: the device goes back to the first axis.
  await panel.getByRole('button', { name: 'Calibrate' }).click();
  const discard = panel.getByRole('button', { name: 'Discard, use the previous axis' });
  await discard.waitFor({ timeout: 30000 });
  await discard.click();
  await waitFor('previous axis restored on the device', async () => /previous axis again/.test(await page.locator('#notice').textContent()), 15000, 100);
  const restored = (await rest(chain, `/commands?device=${SERIAL}`)).commands.find((c) => c.kind === 'set_axis');
  check(restored?.state === 'done' && Math.abs(restored.args.axis[0] - stored[0].axis[0]) < 1e-6, 'set_axis with the first axis done');
  check(!page.errors, 'no page errors');
});

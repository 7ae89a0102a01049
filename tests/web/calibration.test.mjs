// Remote calibration through the UI with the real device: positions 1-2-3, hold still, the proposal with its axis and
// quality, accept (or accept anyway when weak); zero with confirmation; a second proposal discarded on the device.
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
  await waitFor('the result is a proposal', async () => (await result.getAttribute('data-state')) === 'proposed', 10000, 50);
  const text = await result.textContent();
  check(/Axis proposed|Weak axis proposed/.test(text), 'axis proposed');
  // The sign of a new axis follows the calibration's first move, so either direction of the hinge is right.
  const shownAxis = (/Axis v in B\(([^)]*)\)/.exec(text)?.[1] ?? '').split(',').map(Number);
  const dot = shownAxis.length === 3 ? Math.abs(shownAxis[0] * 0.1734 + shownAxis[1] * 0.9835 - shownAxis[2] * 0.0523) : 0;
  check(dot > Math.cos((0.5 * Math.PI) / 180), `axis vector matches the simulated hinge (${shownAxis})`);
  check(text.includes('Axis direction 1σ') && text.includes('Positions used3'), 'quality figures shown');
  await page.screenshot({ path: artifact('calibration-result.png') });
  const stored = (await rest(chain, `/devices/${SERIAL}/calibrations`)).calibrations;
  check(stored.length >= 1 && stored[0].state === 'proposed', 'proposal stored on the server');
  check(await steps.nth(2).getAttribute('data-state') === 'done', 'all three positions shown captured');
  const weak = (await result.getAttribute('data-quality')) === 'weak';
  await panel.getByRole('button', { name: weak ? 'Accept anyway' : 'Accept', exact: true }).click();
  await waitFor('the proposal is applied on the device', async () => (await result.getAttribute('data-state')) === 'applied', 15000, 100);
  // The device had no zero yet: accepting puts it at the first stop, and the result says so.
  check(/The zero (was kept|is now the first calibration stop)\./.test(await result.textContent()), 'the result says what happened to the zero');
  await waitFor('current axis shown after accept', async () => /\(-?0\.17/.test(await panel.locator('.meta').first().textContent()), 10000, 100);

  await panel.getByRole('button', { name: 'Set zero…' }).click();
  const dialog = page.locator('#confirm-dialog');
  await dialog.waitFor({ state: 'visible' });
  await page.screenshot({ path: artifact('calibration-zero-confirm.png') });
  await dialog.getByRole('button', { name: 'Set zero' }).click();
  await waitFor('zero confirmed by the device', async () => /zeroed/.test(await page.locator('#notice').textContent()), 15000, 100);
  const commands = (await rest(chain, `/commands?device=${SERIAL}`)).commands;
  check(commands.some((c) => c.kind === 'zero' && c.state === 'done'), 'zero command done on the server');

  // A second calibration that the operator discards: the device keeps the first axis.
  const before = (await rest(chain, `/devices/${SERIAL}`)).info.axis;
  await panel.getByRole('button', { name: /Calibrate|Try again/ }).click();
  const discard = panel.getByRole('button', { name: 'Discard' });
  await discard.waitFor({ timeout: 30000 });
  await discard.click();
  await waitFor('the proposal is discarded on the device', async () => (await result.getAttribute('data-state')) === 'discarded', 15000, 100);
  const after = await waitFor('the device reports no proposal', async () => {
    const device = await rest(chain, `/devices/${SERIAL}`);
    return device.proposal === null && device.info.proposal_pending === false ? device : null;
  }, 10000, 200);
  check(after.info.axis.every((x, i) => Math.abs(x - before[i]) < 1e-6), 'the first axis is still the device\'s axis');
  check(!page.errors, 'no page errors');
});

// Stored tests: start and stop a named test from the UI, find it in the list, zoom its plot (the span is
// refetched), export CSV (download checked).
import { readFileSync } from 'node:fs';
import { artifact, check, openBrowser, rest, run, startChain, waitFor } from './harness.mjs';

await run('stored-tests', async () => {
  const chain = await startChain({ simArgs: ['--speed', '4', '--hold', '1.5'] });
  await waitFor('device known to the server', async () => (await rest(chain, '/devices')).devices?.length);
  const command = await rest(chain, '/devices/RAMS-SIM-0001/commands/calibrate', { method: 'POST', body: '{}' });
  await waitFor('calibration done (REST)', async () => (await rest(chain, `/commands/${command.id}`)).state === 'done', 30000, 300);

  const { page } = await openBrowser();
  await page.goto(`${chain.base}/#token=${chain.operatorToken}`);
  await page.getByRole('tab', { name: 'Tests' }).click();
  await page.locator('.surface-row[data-serial="RAMS-SIM-0001"]').waitFor();
  await page.getByLabel('Test name').fill('elevator sweep 1');
  await page.getByLabel('Aircraft').fill('D-EABC');
  await page.getByLabel('Notes').fill('full travel, both directions');
  await page.getByLabel('Surface name of RAMS-SIM-0001').fill('left elevator');
  await page.getByRole('button', { name: 'Start test' }).click();
  const row = page.locator('#test-table tr', { hasText: 'elevator sweep 1' });
  await row.waitFor();
  check((await row.textContent()).includes('Recording'), 'running test listed');
  await page.waitForTimeout(4000);
  await row.getByRole('button', { name: 'Stop' }).click();
  await waitFor('test stopped in the list', async () => (await row.textContent()).includes('Stopped'));
  const stored = (await rest(chain, '/tests')).tests.find((t) => t.name === 'elevator sweep 1');
  check(stored?.state === 'stopped' && stored.aircraft === 'D-EABC' && stored.surfaces?.[0]?.surface === 'left elevator', 'test stored with metadata and surfaces');

  // The browser runs in Europe/Berlin (harness): times are shown in that zone, not in UTC.
  const berlin = new Date(stored.start_ns / 1e6).toLocaleString('en-US', { timeZone: 'Europe/Berlin' });
  check((await row.locator('td').nth(4).textContent()) === berlin, `start time in the browser's zone (${berlin})`);
  check((await page.locator('#timezone').textContent()).includes('Europe/Berlin'), 'time zone named on the page');
  await row.getByRole('button', { name: 'Open' }).click();
  const info = page.locator('#series-info');
  await waitFor('history plot loaded', async () => / points/.test(await info.textContent()));
  const before = await info.textContent();
  await page.locator('#test-detail').scrollIntoViewIfNeeded();
  await page.screenshot({ path: artifact('tests-whole.png') });
  const over = page.locator('#history-chart .u-over');
  const box = await over.boundingBox();
  const refetch = page.waitForRequest((request) => request.url().includes(`/tests/${stored.id}/measurements`) && request.url().includes('from_ns='));
  await page.mouse.move(box.x + box.width * 0.3, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.5, box.y + box.height / 2, { steps: 5 });
  await page.mouse.up();
  const request = await refetch;
  const url = new URL(request.url());
  const from = BigInt(url.searchParams.get('from_ns'));
  const to = BigInt(url.searchParams.get('to_ns'));
  check(from > BigInt(stored.start_ns) && to < BigInt(stored.stop_ns) && from < to, 'zoom asks for the selected span');
  check(Number(url.searchParams.get('max_points')) >= 300, 'zoom asks for max_points = plot width');
  await waitFor('plot shows the zoomed span', async () => (await info.textContent()) !== before);
  await page.setViewportSize({ width: 1280, height: 1100 });
  await page.locator('#test-detail').scrollIntoViewIfNeeded();
  await page.screenshot({ path: artifact('tests.png') });

  // The download is exactly the zoomed span, through a signed link that carries no token.
  const downloadEvent = page.waitForEvent('download');
  await page.getByRole('link', { name: 'Download CSV' }).click();
  const download = await downloadEvent;
  const csvUrl = new URL(download.url());
  const spanOf = (q) => [BigInt(q.get('from_ns')), BigInt(q.get('to_ns'))];
  const [csvFrom, csvTo] = spanOf(csvUrl.searchParams);
  check(Math.abs(Number(csvFrom - from)) < 1000 && Math.abs(Number(csvTo - to)) < 1000, `CSV link asks for the zoomed span (${csvUrl.search.slice(0, 70)}…)`);
  check(csvUrl.searchParams.has('signature') && !csvUrl.searchParams.has('token') && !csvUrl.href.includes(chain.operatorToken),
    'the CSV link is signed and carries no token');
  const file = artifact('test-export.csv');
  await download.saveAs(file);
  const lines = readFileSync(file, 'utf8').trim().split('\n');
  check(/t_ns|time/.test(lines[0]) && /angle/.test(lines[0]), `CSV header (${lines[0].slice(0, 80)})`);
  check(lines.length > 100, `CSV has the test's rows (${lines.length - 1})`);
  const [first] = lines.slice(1).map((line) => line.split(','));
  check(/^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{9}Z$/.test(first[8]) && first[9] === 'left elevator', `CSV row has the UTC time and the surface (${first.slice(8)})`);
  const metaEvent = page.waitForEvent('download');
  await page.locator('#meta-download').click();
  const metaDownload = await metaEvent;
  const metaUrl = new URL(metaDownload.url());
  check(metaUrl.pathname.endsWith('/export.json') && metaUrl.searchParams.has('signature') && !metaUrl.searchParams.has('token')
    && !metaUrl.href.includes(chain.operatorToken), 'the metadata link is signed and carries no token');
  const metaFile = artifact('test-export.json');
  await metaDownload.saveAs(metaFile);
  const meta = JSON.parse(readFileSync(metaFile, 'utf8'));
  check(meta.test?.name === 'elevator sweep 1' && meta.surfaces?.[0]?.surface === 'left elevator' && 'limits' in meta.surfaces[0]
    && Math.abs(meta.from_ns - Number(from)) < 1e4, 'the metadata sidecar for the same span (test, surface, limits)');
  await page.setViewportSize({ width: 768, height: 1024 });
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.waitForTimeout(300);
  await page.screenshot({ path: artifact('tests-tablet.png') });
  check(!page.errors, 'no page errors');
});

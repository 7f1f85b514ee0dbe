// Opens reachcast's HTML report in Debian's headless Chromium (Playwright's protocol client
// only: no browser of its own is downloaded) and prints, as JSON, what a person sees there:
// the summary table's figures, each interactive chart as drawn, what hovering a point shows,
// and whether a legend entry hides and shows its series. A screenshot of the page is written
// when a second argument names it.
//   node report_check.js REPORT.html [SCREENSHOT.png]
'use strict';
const path = require('path');
const { chromium } = require('playwright-core');

async function main() {
  const [report, shot] = process.argv.slice(2);
  if (!report) throw new Error('usage: node report_check.js REPORT.html [SCREENSHOT.png]');
  const browser = await chromium.launch({
    executablePath: process.env.REACHCAST_CHROMIUM || '/usr/bin/chromium',
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
           '--disable-component-update', '--disable-sync'],
  });
  try {
    const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
    const errors = [];
    page.on('pageerror', (e) => errors.push(String(e)));
    page.on('request', (r) => { if (!r.url().startsWith('file:') && !r.url().startsWith('data:')) errors.push('request ' + r.url()); });
    await page.goto('file://' + path.resolve(report));
    const out = await page.evaluate(() => {
      const summary = {};
      document.querySelectorAll('#summary-table tr[data-model]').forEach((tr) => {
        const row = {};
        tr.querySelectorAll('td[data-key]').forEach((td) => { row[td.dataset.key] = td.textContent.trim(); });
        row.deployed = tr.children[2].textContent.trim();
        summary[tr.dataset.model] = row;
      });
      const charts = [...document.querySelectorAll('div.chart')].map((c) => ({
        id: c.id,
        drawn: Number(c.getAttribute('data-drawn') || 0),
        series: [...c.querySelectorAll('g.series')].map((g) => g.dataset.series),
        points: c.querySelectorAll('circle.point').length,
      }));
      const tables = [...document.querySelectorAll('table')];
      const overflowing = tables.filter((t) => t.closest('.scroll') === null).length;
      return {
        title: document.title,
        sections: [...document.querySelectorAll('section[id]')].map((s) => s.id),
        contents: document.querySelectorAll('nav a').length,
        summary, charts, tables: tables.length, tables_outside_scroll: overflowing,
        page_width: document.documentElement.scrollWidth,
      };
    });
    // Hover a point of the first chart's topmost series: its values appear in the chart's
    // tooltip.
    const point = page.locator('div.chart').first().locator('g.series').last().locator('circle.point').last();
    if (await point.count()) {
      await point.hover({ force: true });
      out.hover = { shown: await page.locator('div.chart .tip').first().textContent(),
                    expected: await point.getAttribute('data-value') };
      // The first legend entry hides its series, a second click shows it again.
      const chart = page.locator('div.chart').first();
      const button = chart.locator('.legend button').first();
      const group = chart.locator('g.series').first();
      await button.click();
      out.toggle = { hidden: await group.evaluate((g) => getComputedStyle(g).display === 'none'),
                     pressed: await button.getAttribute('aria-pressed') };
      await button.click();
      out.toggle.shown_again = await group.evaluate((g) => getComputedStyle(g).display !== 'none');
    }
    out.errors = errors;
    if (shot) {
      await page.locator('#summary').scrollIntoViewIfNeeded();
      await page.screenshot({ path: shot, fullPage: false });
      if (await page.locator('div.chart').count()) {
        await page.locator('div.chart').first().screenshot({ path: shot.replace(/\.png$/, '') + '_chart.png' });
      }
    }
    process.stdout.write(JSON.stringify(out) + '\n');
  } finally {
    await browser.close();
  }
}

main().catch((e) => { process.stderr.write(String(e && e.stack || e) + '\n'); process.exit(1); });

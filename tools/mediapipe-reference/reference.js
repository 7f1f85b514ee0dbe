#!/usr/bin/env node
// MediaPipe's own face mesh landmarks for reachcast's golden tests.
//   node reference.js OUT.json IMAGE...
// Serves the @mediapipe/face_mesh npm package and the images on localhost, opens one fresh
// page per image in Debian's headless Chromium (WebGL on SwiftShader), runs the legacy
// solution API (static image mode, one face) and writes, per image, the 468 landmarks in
// MediaPipe's normalised image coordinates (x, y in [0, 1] of width and height; z in the
// units of x).
const fs = require('fs');
const http = require('http');
const os = require('os');
const path = require('path');
const {chromium} = require('playwright-core');

const pkg = process.env.MP_PKG || path.resolve(__dirname, '../../third_party/mediapipe/node_modules/@mediapipe/face_mesh');
const types = {'.js': 'text/javascript', '.wasm': 'application/wasm', '.data': 'application/octet-stream',
               '.binarypb': 'application/octet-stream', '.tflite': 'application/octet-stream',
               '.html': 'text/html', '.png': 'image/png', '.jpg': 'image/jpeg'};

async function main() {
  const [out, ...images] = process.argv.slice(2);
  if (!out || images.length === 0) throw new Error('usage: node reference.js OUT.json IMAGE...');
  const server = http.createServer((req, res) => {
    const url = decodeURIComponent(req.url.split('?')[0]);
    let file = null;
    if (url === '/') file = path.join(__dirname, 'page.html');
    else if (url.startsWith('/pkg/')) file = path.join(pkg, path.basename(url));
    else if (url.startsWith('/img/')) file = images[Number(url.slice(5))];
    if (!file || !fs.existsSync(file)) { res.writeHead(404); res.end(); return; }
    res.writeHead(200, {'Content-Type': types[path.extname(file)] || 'application/octet-stream'});
    fs.createReadStream(file).pipe(res);
  });
  await new Promise((r) => server.listen(0, '127.0.0.1', r));
  const port = server.address().port;
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'mp-ref-'));
  const browser = await chromium.launchPersistentContext(profile, {
    executablePath: '/usr/bin/chromium', headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--enable-unsafe-swiftshader', '--use-angle=swiftshader',
           '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run']});
  const result = {source: '@mediapipe/face_mesh ' + require(path.join(pkg, 'package.json')).version +
                          ' in headless Chromium (legacy solution API, static image mode)', images: []};
  for (let i = 0; i < images.length; ++i) {
    const page = await browser.newPage();
    page.on('console', (m) => { if (m.type() === 'error') console.error('page:', m.text()); });
    await page.goto(`http://127.0.0.1:${port}/`);
    const r = await page.evaluate((src) => window.run(src), `/img/${i}`);
    result.images.push({file: path.resolve(images[i]), ...r});
    console.error(`${images[i]}: ${r.width}x${r.height}, ${r.faces.length} face(s)`);
    await page.close();
  }
  await browser.close();
  server.close();
  fs.writeFileSync(out, JSON.stringify(result) + '\n');
}
main().catch((e) => { console.error(e); process.exit(1); });

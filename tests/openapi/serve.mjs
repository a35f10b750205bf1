// The served OpenAPI document's tests share this: otoc-server on a free port
// in a temporary directory, its document, and a teardown however they end.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const HERE = path.dirname(fileURLToPath(import.meta.url));
export const BIN = path.join(HERE, 'node_modules', '.bin');

// Exit 77 (skipped) without the pinned packages, except under CI, where a
// missing install is a failure.
export function needPackages() {
  if (!fs.existsSync(path.join(BIN, 'tsc'))) {
    console.log('SKIP (the pinned packages are not installed: run scripts/setup.sh --test)');
    process.exit(process.env.CI === 'true' ? 1 : 77);
  }
}

// Resolves with { url: 'http://127.0.0.1:PORT/api/v1', dir, stop() }.
export function startServer(server, budgetS) {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'otoc-openapi-'));
  fs.mkdirSync(path.join(dir, 'static'));
  const child = spawn(
    server,
    [
      '--port',
      '0',
      '--data-dir',
      dir,
      '--static-dir',
      path.join(dir, 'static'),
      '--workers',
      '2',
      '--log-level',
      'warn',
    ],
    { stdio: ['ignore', 'pipe', 'inherit'] },
  );
  const stop = () => {
    if (child.exitCode === null) child.kill('SIGKILL');
    fs.rmSync(dir, { recursive: true, force: true });
  };
  process.on('exit', stop);
  const watchdog = setTimeout(() => {
    console.log(`FAIL: not done within ${budgetS} s`);
    process.exit(1);
  }, budgetS * 1000);
  watchdog.unref();
  return new Promise((resolve, reject) => {
    let out = '';
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/listening on (http:\/\/\S+)/);
      if (m) resolve({ url: `${m[1]}/api/v1`, dir, stop });
    });
    child.on('exit', (code) => reject(new Error(`otoc-server exited (${code}) before listening`)));
  });
}

export async function servedDocument(url, dir) {
  const res = await fetch(`${url}/openapi.json`);
  if (res.status !== 200) throw new Error(`GET /openapi.json: ${res.status}`);
  const file = path.join(dir, 'openapi.json');
  fs.writeFileSync(file, await res.text());
  return file;
}

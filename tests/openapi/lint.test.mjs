// The served document under Spectral's standard OpenAPI ruleset (spectral:oas):
// 0 errors and 0 warnings (hints and infos are printed, not counted).
// Usage: node lint.test.mjs OTOC_SERVER
import { execFileSync } from 'node:child_process';
import path from 'node:path';
import { BIN, HERE, needPackages, servedDocument, startServer } from './serve.mjs';

needPackages();
const s = await startServer(process.argv[2], 120);
const file = await servedDocument(s.url, s.dir);
let out;
try {
  out = execFileSync(
    path.join(BIN, 'spectral'),
    ['lint', '--quiet', '--format', 'json', '--ruleset', path.join(HERE, '.spectral.yaml'), file],
    { encoding: 'utf8' },
  );
} catch (e) {
  out = e.stdout; // exits 1 on an error; the results are the same JSON
}
const results = JSON.parse(out.slice(out.indexOf('[')));
const severity = ['error', 'warning', 'info', 'hint'];
const count = (n) => results.filter((r) => r.severity === n).length;
for (const r of results) console.log(`${severity[r.severity]} ${r.code} ${r.path.join('.')}: ${r.message}`);
console.log(`spectral:oas: ${count(0)} errors, ${count(1)} warnings, ${count(2)} infos, ${count(3)} hints`);
s.stop();
process.exit(count(0) + count(1) === 0 ? 0 : 1);

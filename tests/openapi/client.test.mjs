// A TypeScript client generated from the served document (openapi-typescript)
// compiles under tsc --strict with session.ts, which then runs the README's
// session against the same live server through openapi-fetch.
// Usage: node client.test.mjs OTOC_SERVER
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import { BIN, HERE, needPackages, servedDocument, startServer } from './serve.mjs';

needPackages();
const s = await startServer(process.argv[2], 240);
const file = await servedDocument(s.url, s.dir);
// The generated types and the session, compiled where node finds the
// pinned packages (a link to this directory's node_modules).
const work = path.join(s.dir, 'client');
fs.mkdirSync(work);
fs.symlinkSync(path.join(HERE, 'node_modules'), path.join(work, 'node_modules'));
fs.writeFileSync(path.join(work, 'package.json'), '{"type": "module"}\n');
fs.copyFileSync(path.join(HERE, 'tsconfig.json'), path.join(work, 'tsconfig.json'));
fs.copyFileSync(path.join(HERE, 'session.ts'), path.join(work, 'session.ts'));
const run = (cmd, args) => {
  try {
    return execFileSync(cmd, args, { cwd: work, encoding: 'utf8', stdio: ['ignore', 'pipe', 'pipe'] });
  } catch (e) {
    console.log(`FAIL: ${path.basename(cmd)} ${args.join(' ')}\n${e.stdout}${e.stderr}`);
    s.stop();
    process.exit(1);
  }
};
// A default is what the server fills in when a request leaves it out, so
// members with one stay optional in the types (requests and responses alike).
run(path.join(BIN, 'openapi-typescript'), [file, '--default-non-nullable=false', '--output', 'api.d.ts']);
console.log(`generated api.d.ts: ${fs.statSync(path.join(work, 'api.d.ts')).size} bytes`);
run(path.join(BIN, 'tsc'), ['--project', 'tsconfig.json']);
console.log('tsc --strict: no errors');
process.stdout.write(run(process.execPath, ['session.js', s.url]));
s.stop();

// Cargo's runner for wasm32-wasip1 (set by scripts/cross.sh): runs a test
// binary under Node's WASI, e.g.
//   node --experimental-wasi-unstable-preview1 scripts/wasi-run.mjs prog.wasm ARGS...
// The repository is preopened at its own absolute path, so that tests that
// open files by their build-time path (CARGO_MANIFEST_DIR, as the golden
// tests do) find them; STOPGO_WASI_DIRS (colon-separated) replaces that list.
// The exit code is the program's.
import { readFile } from 'node:fs/promises';
import { dirname, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';
import { WASI } from 'node:wasi';
import process from 'node:process';

const [program, ...args] = process.argv.slice(2);
if (!program) {
  console.error('usage: wasi-run.mjs PROGRAM.wasm [ARGS...]');
  process.exit(2);
}
const repo = resolve(dirname(fileURLToPath(import.meta.url)), '..');
const dirs = (process.env.STOPGO_WASI_DIRS ?? repo).split(':').filter((d) => d !== '');
const preopens = Object.fromEntries(dirs.map((d) => [d, d]));
const wasi = new WASI({
  version: 'preview1',
  args: [program, ...args],
  env: process.env,
  preopens,
  returnOnExit: true,
});
const module = await WebAssembly.compile(await readFile(program));
const instance = await WebAssembly.instantiate(module, wasi.getImportObject());
process.exit(wasi.start(instance));

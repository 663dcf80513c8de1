// What the browser tests and the screenshot command share: a real
// `datcos-server demo` on free loopback ports, and Debian's Chromium driven
// by playwright-core.
import { spawn } from 'node:child_process';
import { mkdtempSync, rmSync, writeFileSync, existsSync } from 'node:fs';
import { createServer } from 'node:net';
import { tmpdir } from 'node:os';
import { join, resolve } from 'node:path';
import { chromium } from 'playwright-core';

const ROOT = resolve(import.meta.dirname, '../..');

export function serverBinary() {
  if (process.env.DATCOS_SERVER) return process.env.DATCOS_SERVER;
  const target = process.env.CARGO_TARGET_DIR ?? join(ROOT, 'target');
  return join(target, 'debug', 'datcos-server');
}

export function freePort() {
  return new Promise((done, fail) => {
    const probe = createServer();
    probe.once('error', fail);
    probe.listen(0, '127.0.0.1', () => {
      const { port } = probe.address();
      probe.close(() => done(port));
    });
  });
}

/** A demo server; `restart()` starts it again on the same ports and state. */
export class Demo {
  /** `foxgloveWrites` lets Foxglove clients set parameters; `args` are more flags. */
  static async start({ robots = 5, foxgloveWrites = false, args = [] } = {}) {
    const demo = new Demo();
    demo.dir = mkdtempSync(join(tmpdir(), 'datcos-browser-'));
    demo.token = 'browser-test-token-0123456789abcdef';
    writeFileSync(join(demo.dir, 'token'), `${demo.token}\n`, { mode: 0o600 });
    demo.robots = robots;
    demo.httpPort = await freePort();
    demo.zenohPort = await freePort();
    demo.foxglovePort = await freePort();
    demo.foxgloveUrl = `ws://127.0.0.1:${demo.foxglovePort}`;
    demo.foxgloveWrites = foxgloveWrites;
    demo.args = args;
    demo.url = `http://127.0.0.1:${demo.httpPort}/`;
    await demo.launch();
    return demo;
  }

  async launch() {
    const binary = serverBinary();
    if (!existsSync(binary)) throw new Error(`no server binary at ${binary}: build it first`);
    this.log = '';
    this.process = spawn(binary, [
      'demo', '--robots', String(this.robots),
      '--http', `127.0.0.1:${this.httpPort}`,
      '--zenoh-listen', `tcp/127.0.0.1:${this.zenohPort}`,
      '--token-file', join(this.dir, 'token'),
      '--state-dir', join(this.dir, 'state'),
      '--record-dir', join(this.dir, 'recordings'),
      '--foxglove', `127.0.0.1:${this.foxglovePort}`,
      ...(this.foxgloveWrites ? ['--foxglove-writes'] : []),
      ...this.args,
    ], { stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RUST_LOG: 'warn' } });
    for (const stream of [this.process.stdout, this.process.stderr]) {
      stream.on('data', (chunk) => { this.log += chunk; });
    }
    const deadline = Date.now() + 30_000;
    while (Date.now() < deadline) {
      try {
        if ((await fetch(`${this.url}healthz`)).ok) return;
      } catch {
        // Not listening yet.
      }
      if (this.process.exitCode !== null) break;
      await new Promise((r) => setTimeout(r, 100));
    }
    throw new Error(`the demo did not start:\n${this.log}`);
  }

  async stop(signal = 'SIGTERM') {
    if (!this.process || this.process.exitCode !== null) return;
    const exited = new Promise((r) => this.process.once('exit', r));
    this.process.kill(signal);
    await exited;
  }

  async restart() {
    await this.stop();
    await this.launch();
  }

  /** Stops it and removes its state and recordings. */
  async finish() {
    await this.stop();
    rmSync(this.dir, { recursive: true, force: true });
  }
}

/** Headless Debian Chromium, as this machine's closed network needs it. */
export async function browser() {
  const executablePath = process.env.CHROMIUM ?? '/usr/bin/chromium';
  return chromium.launch({
    executablePath,
    headless: true,
    args: [
      '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
    ],
  });
}

export function percentile(values, q) {
  const sorted = [...values].sort((a, b) => a - b);
  return sorted[Math.round((sorted.length - 1) * q)];
}

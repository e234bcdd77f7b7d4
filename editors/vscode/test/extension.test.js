// Loads extension.js against stand-ins for the `vscode` API and the language client, and
// checks the command it starts the server with. Run with `npm test` in editors/vscode.
"use strict";

const assert = require("node:assert/strict");
const Module = require("node:module");
const path = require("node:path");
const test = require("node:test");

function loadExtension(settings) {
  const started = [];
  const fakes = {
    vscode: {
      workspace: {
        getConfiguration: (section) => ({
          get: (key, fallback) => settings[`${section}.${key}`] ?? fallback,
        }),
      },
      commands: { registerCommand: (name, fn) => ({ name, fn, dispose() {} }) },
    },
    "vscode-languageclient/node": {
      TransportKind: { stdio: 0 },
      LanguageClient: class {
        constructor(id, name, serverOptions, clientOptions) {
          Object.assign(this, { id, name, serverOptions, clientOptions, running: false });
          started.push(this);
        }
        async start() { this.running = true; }
        async stop() { this.running = false; }
        dispose() {}
      },
    },
  };
  const original = Module._load;
  Module._load = function (request, ...rest) {
    return request in fakes ? fakes[request] : original.call(this, request, ...rest);
  };
  const file = path.join(__dirname, "..", "extension.js");
  delete require.cache[file];
  try {
    return { extension: require(file), started };
  } finally {
    Module._load = original;
  }
}

test("starts `tmpc lsp` over stdio for tmp documents", async () => {
  const { extension, started } = loadExtension({});
  const context = { subscriptions: [] };
  await extension.activate(context);
  assert.equal(started.length, 1);
  const client = started[0];
  assert.deepEqual(client.serverOptions, { command: "tmpc", args: ["lsp"], transport: 0 });
  assert.deepEqual(client.clientOptions.documentSelector.map((s) => s.language), ["tmp", "tmp"]);
  assert.ok(client.running);
  assert.ok(context.subscriptions.some((s) => s.name === "tmp.restartServer"));
  await extension.deactivate();
  assert.ok(!client.running);
});

test("honours tmp.server.command and extraArgs, and restarts on request", async () => {
  const { extension, started } = loadExtension({
    "tmp.server.command": "/venv/bin/python",
    "tmp.server.extraArgs": ["-m", "tmpdsl"],
  });
  const context = { subscriptions: [] };
  await extension.activate(context);
  assert.deepEqual(started[0].serverOptions.args, ["-m", "tmpdsl", "lsp"]);
  assert.equal(started[0].serverOptions.command, "/venv/bin/python");
  const restart = context.subscriptions.find((s) => s.name === "tmp.restartServer");
  await restart.fn();
  assert.equal(started.length, 2);
  assert.ok(!started[0].running && started[1].running);
});

// Starts `tmpc lsp` over stdio for .tmp files; everything else comes from the server.
"use strict";

const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function serverOptions() {
  const config = vscode.workspace.getConfiguration("tmp.server");
  const command = config.get("command", "tmpc");
  const args = [...config.get("extraArgs", []), "lsp"];
  return { command, args, transport: TransportKind.stdio };
}

async function start(context) {
  client = new LanguageClient(
    "tmp",
    "tmp language server",
    serverOptions(),
    { documentSelector: [{ scheme: "file", language: "tmp" }, { scheme: "untitled", language: "tmp" }] },
  );
  await client.start();
  context.subscriptions.push(client);
}

async function activate(context) {
  context.subscriptions.push(
    vscode.commands.registerCommand("tmp.restartServer", async () => {
      if (client) {
        await client.stop();
      }
      await start(context);
    }),
  );
  await start(context);
}

async function deactivate() {
  if (client) {
    await client.stop();
  }
}

module.exports = { activate, deactivate };

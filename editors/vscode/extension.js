// Starts `btlang lsp` for .bt files and the YAML files the settings name as specs.
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("btlang");
  const [command, ...args] = config.get("server.command", ["btlang", "lsp"]);
  client = new LanguageClient(
    "btlang",
    "btlang",
    { command, args },
    {
      documentSelector: [
        { scheme: "file", language: "btlang" },
        { scheme: "file", language: "yaml", pattern: config.get("yamlFiles", "**/specs/**/*.{yaml,yml}") },
      ],
      initializationOptions: { checkOnSave: config.get("checkOnSave", false) },
    }
  );
  context.subscriptions.push(client);
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };

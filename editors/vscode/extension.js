// The VS Code client of `amarlc lsp`: starts the server on stdio for missions, domains and maps, and adds
// "amarlc: Verify this mission with Storm" (the server's amarlc.verify command, with progress and a cancel
// button in the notification).
const vscode = require("vscode");
const { LanguageClient, TransportKind } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const config = vscode.workspace.getConfiguration("amarlc");
  const [command, ...args] = config.get("server.command") || ["amarlc", "lsp"];
  const server = { command, args, transport: TransportKind.stdio };
  client = new LanguageClient("amarlc", "amarlc", server, {
    documentSelector: [
      { scheme: "file", language: "amarl-mission" },
      { scheme: "file", language: "amarl-domain" },
      { scheme: "file", language: "amarl-map" },
    ],
    initializationOptions: {
      deepCheck: config.get("deepCheck"),
      memoryMB: config.get("verifyMemoryMB"),
    },
  });
  context.subscriptions.push(
    vscode.commands.registerCommand("amarlc.verifyMission", async () => {
      const editor = vscode.window.activeTextEditor;
      if (!editor || editor.document.languageId !== "amarl-mission") {
        vscode.window.showErrorMessage("amarlc: open a mission (*.req) to verify it");
        return;
      }
      await editor.document.save();
      const result = await vscode.commands.executeCommand("amarlc.verify", editor.document.uri.toString());
      if (result && result.summary) {
        vscode.window.showInformationMessage(`amarlc: ${result.summary}`);
      }
    })
  );
  client.start();
  context.subscriptions.push(client);
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };

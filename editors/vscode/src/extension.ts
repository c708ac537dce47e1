// The choreo extension's client: starts `choreo lsp` and connects VS Code to it over stdio.
// Colours (the TextMate grammar), snippets and the language configuration are declarative and
// need no code; everything the checker knows (diagnostics, hover, completion, go to
// definition, formatting, the outline) comes from the language server.

import * as vscode from "vscode";
import {
  LanguageClient,
  LanguageClientOptions,
  ServerOptions,
  TransportKind,
} from "vscode-languageclient/node";

let client: LanguageClient | undefined;

function serverOptions(): ServerOptions {
  const config = vscode.workspace.getConfiguration("choreo");
  const command = config.get<string>("server.path", "choreo");
  const args = [...config.get<string[]>("server.args", []), "lsp"];
  // TransportKind.stdio makes the client append `--stdio`, which `choreo lsp` accepts
  return { command, args, transport: TransportKind.stdio };
}

async function startClient(): Promise<void> {
  const clientOptions: LanguageClientOptions = {
    documentSelector: [
      { scheme: "file", language: "choreo" },
      { scheme: "untitled", language: "choreo" },
    ],
  };
  client = new LanguageClient("choreo", "choreo language server", serverOptions(), clientOptions);
  try {
    await client.start();
  } catch (error) {
    const path = vscode.workspace.getConfiguration("choreo").get<string>("server.path", "choreo");
    void vscode.window.showErrorMessage(
      `choreo: could not start the language server \`${path} lsp\` (${String(error)}). ` +
        "Install the choreo toolchain or point the setting choreo.server.path at its `choreo` program.",
    );
  }
}

export async function activate(context: vscode.ExtensionContext): Promise<void> {
  context.subscriptions.push(
    vscode.commands.registerCommand("choreo.restartServer", async () => {
      await client?.stop();
      await startClient();
    }),
    vscode.workspace.onDidChangeConfiguration(async (event) => {
      if (event.affectsConfiguration("choreo.server")) {
        await client?.stop();
        await startClient();
      }
    }),
  );
  await startClient();
}

export async function deactivate(): Promise<void> {
  await client?.stop();
}

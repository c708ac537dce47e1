// Tokenise scenario files with the TextMate engine VS Code itself uses (vscode-textmate on the
// Oniguruma regex engine compiled to WebAssembly, vscode-oniguruma) and print every token with
// its scopes as JSON, for tests/test_highlight.py to compare with snapshots and with the parser.
//
// Usage: node tokenize.mjs GRAMMAR.tmLanguage.json FILE...
// Output: {"files": [{"path": FILE, "lines": [[[TEXT, [SCOPE...]], ...], ...]}]}
// Lines are split as choreolang.source.SourceFile splits them: at "\n", a "\r" before it
// dropped, no extra line after a final newline.

import { readFileSync } from "node:fs";
import { createRequire } from "node:module";

import oniguruma from "vscode-oniguruma";
import textmate from "vscode-textmate";

const require = createRequire(import.meta.url);

async function loadRegistry(grammarPath) {
  const wasm = readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm"));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const grammarText = readFileSync(grammarPath, "utf8");
  return new textmate.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (text) => new oniguruma.OnigString(text),
    }),
    loadGrammar: async (scopeName) =>
      scopeName === "source.choreo" ? textmate.parseRawGrammar(grammarText, grammarPath) : null,
  });
}

function splitLines(text) {
  const lines = text.split("\n").map((line) => (line.endsWith("\r") ? line.slice(0, -1) : line));
  if (text.endsWith("\n")) lines.pop();
  return lines;
}

function tokenizeFile(grammar, path) {
  let ruleStack = textmate.INITIAL;
  const lines = [];
  for (const line of splitLines(readFileSync(path, "utf8"))) {
    const result = grammar.tokenizeLine(line, ruleStack);
    if (result.stoppedEarly) throw new Error(`${path}: tokenisation stopped early`);
    // Token offsets count UTF-16 code units; the text itself is what Python needs.
    lines.push(
      result.tokens.map((token, i) => {
        const end = i + 1 < result.tokens.length ? result.tokens[i + 1].startIndex : line.length;
        return [line.slice(token.startIndex, end), token.scopes];
      }),
    );
    ruleStack = result.ruleStack;
  }
  return { path, lines };
}

async function main() {
  const [grammarPath, ...files] = process.argv.slice(2);
  if (!grammarPath || files.length === 0) {
    process.stderr.write("usage: node tokenize.mjs GRAMMAR FILE...\n");
    process.exit(2);
  }
  const registry = await loadRegistry(grammarPath);
  const grammar = await registry.loadGrammar("source.choreo");
  if (grammar === null) throw new Error(`${grammarPath}: no grammar for source.choreo`);
  const output = { files: files.map((path) => tokenizeFile(grammar, path)) };
  process.stdout.write(JSON.stringify(output) + "\n");
}

main().catch((error) => {
  process.stderr.write(`${error.stack || error}\n`);
  process.exit(1);
});

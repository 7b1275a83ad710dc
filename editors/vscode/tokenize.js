// Tokenizes .bt files with the extension's TextMate grammar, as VS Code does (vscode-textmate with
// vscode-oniguruma): prints, per file, the lines, the tokens and whether the grammar ends the file
// with a region still open (an unmatched begin). Used by tests/test_editor_grammar.py:
//   node tokenize.js NODE_MODULES_DIR GRAMMAR FILE...
const path = require("path");
const fs = require("fs");
const modules = process.argv[2];
const vsctm = require(path.join(modules, "vscode-textmate"));
const oniguruma = require(path.join(modules, "vscode-oniguruma"));

const wasm = fs.readFileSync(path.join(modules, "vscode-oniguruma", "release", "onig.wasm")).buffer;
oniguruma.loadWASM(wasm).then(async () => {
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async () => vsctm.parseRawGrammar(fs.readFileSync(process.argv[3], "utf8"), process.argv[3]),
  });
  const grammar = await registry.loadGrammar("source.btlang");
  const out = [];
  for (const file of process.argv.slice(4)) {
    let stack = vsctm.INITIAL;
    let tokens = 0;
    const scopes = new Set();
    for (const line of fs.readFileSync(file, "utf8").split(/\r?\n/)) {
      const r = grammar.tokenizeLine(line, stack);
      tokens += r.tokens.length;
      for (const t of r.tokens) for (const s of t.scopes) scopes.add(s);
      stack = r.ruleStack;
    }
    out.push({ file, tokens, open: stack.depth - 1, scopes: [...scopes].sort() });
  }
  process.stdout.write(JSON.stringify(out));
});

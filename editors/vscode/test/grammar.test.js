// Tokenizes .tmp text with the real TextMate engine (vscode-textmate + vscode-oniguruma)
// and checks the scopes that themes colour. Run with `npm test` in editors/vscode.
"use strict";

const assert = require("node:assert/strict");
const fs = require("node:fs");
const path = require("node:path");
const test = require("node:test");
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const GRAMMAR = path.join(__dirname, "..", "syntaxes", "tmp.tmLanguage.json");

async function loadGrammar() {
  const wasm = fs.readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm")).buffer;
  await oniguruma.loadWASM(wasm);
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async () => vsctm.parseRawGrammar(fs.readFileSync(GRAMMAR, "utf8"), GRAMMAR),
  });
  return registry.loadGrammar("source.tmp");
}

// Every non-blank token of `text` as [text, innermost scope, all scopes].
function tokenize(grammar, text) {
  const tokens = [];
  let state = vsctm.INITIAL;
  for (const line of text.split("\n")) {
    const r = grammar.tokenizeLine(line, state);
    for (const t of r.tokens) {
      const s = line.substring(t.startIndex, t.endIndex);
      if (s.trim()) tokens.push([s.trim(), t.scopes[t.scopes.length - 1], t.scopes.join(" ")]);
    }
    state = r.ruleStack;
  }
  return tokens;
}

function scopesOf(tokens, text) {
  return tokens.filter((t) => t[0] === text).map((t) => t[1]);
}

const SPEC = `# a comment with keywords: robot goal
param N = 20  # trailing
param chef_step = ceil(N / 10)
type Mode = {idle, busy}
workspace {
  bounds (0, 0) .. (10, 6)
  region foodprep = rect (3, 1) .. (7, 5) cells N x N
  obstacle counter = box (4, 5.5) .. (8, 6) height 0.9
}
robot pr2 {
  body urdf "models/pr2.urdf"
  roadmap prm 80 seed 1 connect 8
  place sink = (9.2, 1.4) facing -90
  link dock -- sink
  start dock
  var energy: 0..100 = 100
  action move(to: place) { pre adjacent(to); eff at := to; energy -= length(to) }
  action wait { eff energy -= 1 }
}
agent chef[2] {
  moves in foodprep step 1
}
outline fetch = move*, pick(?x) | wait?
goal served: eventually holding
require clear: always distance(pr2, chef) >= 1.0 implies chef[0].col != 2
assume apart: initially true
`;

test("declarations name what they declare", async () => {
  const tokens = tokenize(await loadGrammar(), SPEC);
  assert.deepEqual(scopesOf(tokens, "N")[0], "variable.other.constant.param.tmp");
  assert.deepEqual(scopesOf(tokens, "Mode"), ["entity.name.type.enum.tmp"]);
  assert.deepEqual(scopesOf(tokens, "foodprep")[0], "entity.name.type.region.tmp");
  assert.deepEqual(scopesOf(tokens, "counter"), ["entity.name.type.region.tmp"]);
  assert.deepEqual(scopesOf(tokens, "pr2")[0], "entity.name.type.agent.tmp");
  assert.deepEqual(scopesOf(tokens, "chef")[0], "entity.name.type.agent.tmp");
  assert.deepEqual(scopesOf(tokens, "sink")[0], "entity.name.constant.place.tmp");
  assert.deepEqual(scopesOf(tokens, "energy")[0], "variable.other.definition.tmp");
  assert.deepEqual(scopesOf(tokens, "move")[0], "entity.name.function.action.tmp");
  assert.deepEqual(scopesOf(tokens, "wait")[0], "entity.name.function.action.tmp");
  assert.deepEqual(scopesOf(tokens, "fetch"), ["entity.name.function.outline.tmp"]);
  for (const label of ["served", "clear", "apart"]) {
    assert.deepEqual(scopesOf(tokens, label), ["entity.name.label.tmp"], label);
  }
  // An action's parameter and its type.
  assert.deepEqual(scopesOf(tokens, "to")[0], "variable.parameter.tmp");
  assert.deepEqual(scopesOf(tokens, "place")[1], "storage.type.tmp");
});

test("uses of names are plain variables, not declarations", async () => {
  const tokens = tokenize(await loadGrammar(), SPEC);
  assert.deepEqual(scopesOf(tokens, "N").slice(1), Array(3).fill("variable.other.tmp"));
  assert.deepEqual(scopesOf(tokens, "dock"), ["variable.other.tmp", "variable.other.tmp"]);
  assert.deepEqual(scopesOf(tokens, "holding"), ["variable.other.tmp"]);
  assert.deepEqual(scopesOf(tokens, "chef").slice(1), ["variable.other.tmp", "variable.other.tmp"]);
});

test("keywords, operators, literals and comments", async () => {
  const tokens = tokenize(await loadGrammar(), SPEC);
  assert.equal(tokens[0][1], "punctuation.definition.comment.tmp");
  assert.equal(tokens[1][1], "comment.line.number-sign.tmp", "keywords inside comments stay comment");
  assert.deepEqual(scopesOf(tokens, "trailing"), ["comment.line.number-sign.tmp"]);
  assert.deepEqual(scopesOf(tokens, "eventually"), ["keyword.control.temporal.tmp"]);
  assert.deepEqual(scopesOf(tokens, "always"), ["keyword.control.temporal.tmp"]);
  assert.deepEqual(scopesOf(tokens, "initially"), ["keyword.control.temporal.tmp"]);
  assert.deepEqual(scopesOf(tokens, "x"), ["keyword.operator.cells.tmp", "variable.parameter.unknown.tmp"]);
  assert.deepEqual(scopesOf(tokens, "?")[0], "punctuation.definition.variable.tmp");
  assert.deepEqual(scopesOf(tokens, "?")[1], "keyword.operator.outline.tmp");
  assert.deepEqual(scopesOf(tokens, "adjacent"), ["support.function.builtin.tmp"]);
  assert.deepEqual(scopesOf(tokens, "distance"), ["support.function.builtin.tmp"]);
  assert.deepEqual(scopesOf(tokens, "ceil"), ["support.function.builtin.tmp"]);
  assert.deepEqual(scopesOf(tokens, "at"), ["variable.language.at.tmp"]);
  assert.deepEqual(scopesOf(tokens, ":="), ["keyword.operator.assignment.compound.tmp"]);
  assert.deepEqual(scopesOf(tokens, "-="), Array(2).fill("keyword.operator.assignment.compound.tmp"));
  assert.deepEqual(scopesOf(tokens, "--"), ["keyword.operator.link.tmp"]);
  assert.deepEqual(scopesOf(tokens, "col"), ["variable.other.property.tmp"]);
  assert.deepEqual(scopesOf(tokens, "models/pr2.urdf"), ["string.quoted.double.tmp"]);
  assert.deepEqual(scopesOf(tokens, "true"), ["constant.language.boolean.tmp"]);
  for (const n of ["20", "5.5", "0.9", "100", "1.0"]) {
    assert.ok(scopesOf(tokens, n).every((s) => s === "constant.numeric.tmp"), n);
    assert.ok(scopesOf(tokens, n).length > 0, n);
  }
  for (const kw of ["workspace", "robot", "agent", "start", "link", "roadmap", "body"]) {
    assert.deepEqual(scopesOf(tokens, kw), ["keyword.other.declaration.tmp"], kw);
  }
  for (const kw of ["pre", "eff", "cells", "height", "facing", "seed", "connect", "moves", "step"]) {
    assert.ok(scopesOf(tokens, kw).length > 0, kw);
    assert.ok(scopesOf(tokens, kw).every((s) => s === "keyword.other.tmp"), kw);
  }
  for (const kw of ["rect", "box", "urdf", "prm"]) {
    assert.deepEqual(scopesOf(tokens, kw), ["storage.type.tmp"], kw);
  }
});

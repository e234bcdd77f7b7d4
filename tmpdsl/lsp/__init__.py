"""The language server (`tmpdsl.lsp.server`, pygls) and its index of a spec's names and
scopes (`tmpdsl.lsp.index`)."""

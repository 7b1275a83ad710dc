"""The language server (`btlang lsp`, the ``lsp`` extra): :mod:`.analysis` knows a document
without any protocol machinery, :mod:`.server` speaks LSP over stdio with pygls."""

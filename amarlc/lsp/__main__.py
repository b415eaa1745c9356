"""python -m amarlc.lsp: the language server on stdin/stdout."""

from amarlc.lsp.server import main

main()

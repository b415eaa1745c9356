"""`amarlc lsp`: the language server for missions (*.req), domains (*.domain) and ASCII maps (*.map).

It drives the same front end as the CLI (`amarlc.front`: one parser, one set of checks and messages) and only
converts its values to the Language Server Protocol: `project` keeps the open files and what was read from
them, `features` answers the editor's requests, `verification` runs `amarlc check` in a background process,
`server` is the pygls glue.
"""

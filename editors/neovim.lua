-- amarlc's language server in Neovim (0.7 or later): put this in your init.lua, or :luafile it.
-- Missions (*.req), domains (*.domain) and maps (*.map) get diagnostics as you type, completion (<C-x><C-o>),
-- hover (K), go to definition (gd), references (gr), and rename, formatting and code actions through
-- vim.lsp.buf.rename(), vim.lsp.buf.formatting() and vim.lsp.buf.code_action(). Neovim 0.7 maps none of
-- these itself (K runs 'keywordprg', man): the keys are mapped below, in the buffers amarlc serves.
vim.cmd([[
  augroup amarlc_filetypes
    autocmd!
    autocmd BufRead,BufNewFile *.req setfiletype amarl-mission
    autocmd BufRead,BufNewFile *.domain setfiletype amarl-domain
    autocmd BufRead,BufNewFile *.map setfiletype amarl-map
  augroup END
]])

local function start_amarlc()
  local file = vim.api.nvim_buf_get_name(0)
  local root = vim.fn.fnamemodify(file, ':p:h')
  local client = vim.lsp.start_client({
    name = 'amarlc',
    -- the server: `amarlc lsp` on the PATH, or set vim.g.amarlc_command = { '/path/to/.venv/bin/amarlc', 'lsp' }
    cmd = vim.g.amarlc_command or { 'amarlc', 'lsp' },
    root_dir = root,
    -- deepCheck = false: no background `amarlc explain` (the checks that need Storm) on open and save
    init_options = vim.g.amarlc_init_options or { deepCheck = true },
  })
  if client then
    vim.lsp.buf_attach_client(0, client)
    vim.bo.omnifunc = 'v:lua.vim.lsp.omnifunc'
    local keys = { buffer = 0, silent = true }
    vim.keymap.set('n', 'K', vim.lsp.buf.hover, vim.tbl_extend('force', keys, { desc = 'amarlc: hover' }))
    vim.keymap.set('n', 'gd', vim.lsp.buf.definition, vim.tbl_extend('force', keys, { desc = 'amarlc: definition' }))
    vim.keymap.set('n', 'gr', vim.lsp.buf.references, vim.tbl_extend('force', keys, { desc = 'amarlc: references' }))
  end
end

vim.api.nvim_create_autocmd('FileType', {
  pattern = { 'amarl-mission', 'amarl-domain', 'amarl-map' },
  callback = start_amarlc,
})

-- :AmarlcVerify runs `amarlc check` on the saved mission in the background (progress in :messages;
-- the verdicts come back as information diagnostics).
vim.api.nvim_create_user_command('AmarlcVerify', function()
  vim.cmd('write')
  vim.lsp.buf.execute_command({ command = 'amarlc.verify', arguments = { vim.uri_from_bufnr(0) } })
end, {})

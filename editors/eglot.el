;;; amarlc's language server in Emacs with eglot (Emacs 29 or later): add this to your init file.
;; Missions (*.req), domains (*.domain) and maps (*.map) get diagnostics as you type (flymake), completion,
;; eldoc hover, xref (go to definition, references), eglot-rename, eglot-format and code actions.

(define-derived-mode amarl-mission-mode prog-mode "amarl-mission"
  "Major mode for amarlc missions."
  (setq-local comment-start "# "))
(define-derived-mode amarl-domain-mode prog-mode "amarl-domain"
  "Major mode for amarlc domains."
  (setq-local comment-start "# "))
(define-derived-mode amarl-map-mode prog-mode "amarl-map"
  "Major mode for amarlc ASCII maps."
  (setq-local comment-start "// "))

(add-to-list 'auto-mode-alist '("\\.req\\'" . amarl-mission-mode))
(add-to-list 'auto-mode-alist '("\\.domain\\'" . amarl-domain-mode))
(add-to-list 'auto-mode-alist '("\\.map\\'" . amarl-map-mode))

(with-eval-after-load 'eglot
  (add-to-list 'eglot-server-programs
               '((amarl-mission-mode amarl-domain-mode amarl-map-mode)
                 . ("amarlc" "lsp" :initializationOptions (:deepCheck t)))))

(add-hook 'amarl-mission-mode-hook #'eglot-ensure)
(add-hook 'amarl-domain-mode-hook #'eglot-ensure)
(add-hook 'amarl-map-mode-hook #'eglot-ensure)

(defun amarlc-verify ()
  "Verify the current mission with Storm in the background (amarlc check)."
  (interactive)
  (save-buffer)
  (eglot-execute-command (eglot--current-server-or-lose) "amarlc.verify"
                         (vector (eglot--path-to-uri (buffer-file-name)))))

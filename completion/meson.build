# Bash completion for every command: one script, installed under each
# command's name so that bash-completion loads it on first use.
compdir = get_option('datadir') / 'bash-completion' / 'completions'
foreach cmd : ['gsc-match', 'gsc-index', 'gsc-query', 'gsc-gen', 'gsc-serve']
  install_data('gsc', rename: cmd, install_dir: compdir)
endforeach

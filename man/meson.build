# Man pages, made from each command's --help and --version by help2man
# (Debian's help2man) so that they never disagree with the commands; the
# .h2m files add the name line, examples, files and environment.
# Installed by meson install into mandir/man1.
help2man = find_program('help2man', required: get_option('man'))
man_pages = []
if help2man.found()
  foreach cmd : [['gsc-match', gsc_match], ['gsc-index', gsc_index_exe],
                 ['gsc-query', gsc_query], ['gsc-gen', gsc_gen],
                 ['gsc-serve', gsc_serve]]
    man_pages += custom_target(cmd[0] + '.1',
      input: [cmd[0] + '.h2m', 'common.h2m'],
      output: cmd[0] + '.1',
      command: [help2man, '--no-info', '--no-discard-stderr',
        '--include', '@INPUT0@', '--include', '@INPUT1@',
        '--output', '@OUTPUT@', cmd[1]],
      depends: cmd[1],
      build_by_default: true,
      install: true,
      install_dir: get_option('mandir') / 'man1')
  endforeach
endif

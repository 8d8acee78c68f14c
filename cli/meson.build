cli_common = static_library('gsc-cli', 'common.c', 'draw.c', 'output.c',
  dependencies: [gsc_dep, cairo_dep])
cli_dep = declare_dependency(link_with: cli_common,
  include_directories: include_directories('.'),
  dependencies: [gsc_dep, cairo_dep])

gsc_match = executable('gsc-match', 'gsc-match.c',
  dependencies: [cli_dep], install: true)

gsc_gen = executable('gsc-gen', 'gsc-gen.c',
  dependencies: [cli_dep], install: true)

gsc_index_exe = executable('gsc-index', 'gsc-index.c',
  dependencies: [cli_dep, gsc_index_dep], install: true)
gsc_query = executable('gsc-query', 'gsc-query.c',
  dependencies: [cli_dep, gsc_index_dep], install: true)

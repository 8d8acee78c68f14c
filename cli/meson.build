# Installed commands find libgsc and libgsc-index wherever the prefix puts
# them, without LD_LIBRARY_PATH.
install_rpath = get_option('prefix') / get_option('libdir')

cli_common = static_library('gsc-cli', 'common.c', 'draw.c', 'output.c',
  dependencies: [gsc_dep, gen_dep, cairo_dep])
cli_dep = declare_dependency(link_with: cli_common,
  include_directories: include_directories('.'),
  dependencies: [gsc_dep, gen_dep, cairo_dep])

gsc_match = executable('gsc-match', 'gsc-match.c',
  dependencies: [cli_dep], install: true, install_rpath: install_rpath)

gsc_gen = executable('gsc-gen', 'gsc-gen.c',
  dependencies: [cli_dep], install: true, install_rpath: install_rpath)

gsc_index_exe = executable('gsc-index', 'gsc-index.c',
  dependencies: [cli_dep, gsc_index_dep, gsc_dist_dep], install: true, install_rpath: install_rpath)
gsc_query = executable('gsc-query', 'gsc-query.c',
  dependencies: [cli_dep, gsc_index_dep], install: true, install_rpath: install_rpath)

# Installed commands find libgsc and libgsc-index wherever the prefix puts
# them, without LD_LIBRARY_PATH.
install_rpath = get_option('prefix') / get_option('libdir')

# output.c writes a query's results: the index headers, not the library.
# graph-note.c calls the library; only gsc-query and gsc-serve use it, and
# an archive's object is linked only where it is used.
cli_common = static_library('gsc-cli', 'common.c', 'draw.c', 'output.c', 'graph-note.c',
  dependencies: [gsc_dep, gen_dep, cairo_dep,
    gsc_index_dep.partial_dependency(compile_args: true, includes: true)])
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
  dependencies: [cli_dep, gsc_index_dep, gsc_dist_dep], install: true, install_rpath: install_rpath)

# The query server; its page (serve-page.html) is compiled in.
serve_page = custom_target('serve-page',
  input: 'serve-page.html', output: 'serve-page.h',
  command: [find_program('python3'), files('embed.py'), '@INPUT@', '@OUTPUT@',
    'serve_page'])
gsc_serve = executable('gsc-serve', 'gsc-serve.c', serve_page,
  dependencies: [cli_dep, gsc_index_dep, microhttpd_dep, thread_dep], install: true, install_rpath: install_rpath)

sqlite_dep = dependency('sqlite3')
xxhash_dep = dependency('libxxhash')
# The stored BLOBs' streams (blob.c): zlib's format (RFC 1950), written
# and read by libdeflate.
deflate_dep = dependency('libdeflate')
flann_dep = cc.find_library('flann', has_headers: ['flann/flann.h'])

index_src = files('store.c', 'blob.c', 'prefilter.c', 'query.c', 'graph.c', 'ingest.c', 'shard.c', 'wire.c')
libgsc_index = library('gsc-index', index_src,
  c_args: ['-DGSC_BUILDING'],
  include_directories: include_directories('.'),
  dependencies: [gsc_dep, sqlite_dep, xxhash_dep, deflate_dep, flann_dep, thread_dep],
  gnu_symbol_visibility: 'hidden',
  version: meson.project_version(),
  install: true)
libgsc_index_static = static_library('gsc-index-static', index_src,
  c_args: ['-DGSC_BUILDING'],
  include_directories: include_directories('.'),
  dependencies: [gsc_static_dep, sqlite_dep, xxhash_dep, deflate_dep, flann_dep, thread_dep])
gsc_index_dep = declare_dependency(link_with: libgsc_index,
  include_directories: include_directories('.'),
  dependencies: [gsc_dep, thread_dep])
gsc_index_static_dep = declare_dependency(link_with: libgsc_index_static,
  include_directories: include_directories('.'),
  dependencies: [gsc_static_dep, sqlite_dep, xxhash_dep, deflate_dep, flann_dep, thread_dep])
install_headers('gsc-index.h', 'gsc-query.h', subdir: 'gsc')
pkg.generate(libgsc_index, description: 'gsc shape store and retrieval',
  subdirs: 'gsc', requires: ['gsc'])

# The batch jobs and sharded queries over MPI ranks (dist.c; gsc-dist.h):
# linked into gsc-index and gsc-query only, so that libgsc-index and its
# other users never load MPI.
mpi_dep = dependency('mpi', language: 'c', required: get_option('mpi'))
libgsc_dist = static_library('gsc-dist', mpi_dep.found() ? 'dist.c' : 'dist-stub.c',
  include_directories: include_directories('.'),
  dependencies: [gsc_index_dep, mpi_dep, xxhash_dep, thread_dep])
gsc_dist_dep = declare_dependency(link_with: libgsc_dist,
  include_directories: include_directories('.'),
  dependencies: [gsc_index_dep, mpi_dep, thread_dep])

# The version, for gsc_version() and GSC_VERSION.
gsc_version_h = configure_file(input: 'gsc-version.h.in', output: 'gsc-version.h',
  configuration: {'VERSION': meson.project_version(),
    'MAJOR': meson.project_version().split('.')[0],
    'MINOR': meson.project_version().split('.')[1],
    'PATCH': meson.project_version().split('.')[2]})

core_src = files(
  'error.c',
  'version.c',
  'io.c',
  'contour.c',
  'image.c',
  'trace.c',
  'curvature.c',
  'desc.c',
  'sc.c',
  'match.c',
  'assign.c',
  'retrieval.c',
  'labels.c',
  'diffusion.c',
)
core_headers = files('gsc.h', 'gsc-error.h', 'gsc-io.h', 'gsc-contour.h', 'gsc-desc.h',
  'gsc-match.h', 'gsc-retrieval.h') + [gsc_version_h]

core_inc = include_directories('.')
libgsc = library('gsc', core_src,
  c_args: ['-DGSC_BUILDING'],
  include_directories: core_inc,
  dependencies: [m_dep, image_deps, thread_dep],
  gnu_symbol_visibility: 'hidden',
  version: meson.project_version(),
  install: true)
# A static twin for tests and benchmarks that reach private helpers.
libgsc_static = static_library('gsc-static', core_src,
  c_args: ['-DGSC_BUILDING'],
  include_directories: core_inc,
  dependencies: [m_dep, image_deps, thread_dep])

gsc_dep = declare_dependency(link_with: libgsc, include_directories: core_inc,
  dependencies: [m_dep, thread_dep])
gsc_static_dep = declare_dependency(link_with: libgsc_static,
  include_directories: core_inc, dependencies: [m_dep, image_deps, thread_dep])

install_headers(core_headers, subdir: 'gsc')
pkg = import('pkgconfig')
pkg.generate(libgsc, description: 'geodesic shape context shape retrieval',
  subdirs: 'gsc')

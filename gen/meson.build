# The shape generator (gsc-gen, the tests, the benchmarks): parametric
# silhouettes rasterised with cairo.  A library of its own, outside libgsc,
# so that the engine and its pkg-config name neither cairo nor its
# dependencies.  Not installed: the commands link it in.
gen_inc = include_directories('.')
libgsc_gen = static_library('gsc-gen', 'shapegen.c',
  include_directories: [gen_inc, core_inc],
  dependencies: [m_dep, cairo_dep])
gen_dep = declare_dependency(link_with: libgsc_gen, include_directories: gen_inc,
  dependencies: [cairo_dep])

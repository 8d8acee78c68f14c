project('gsc', 'c',
  version: '0.1.0',
  license: 'MIT',
  meson_version: '>=1.0',
  default_options: ['c_std=c11', 'warning_level=3', 'buildtype=release'])

cc = meson.get_compiler('c')
add_project_arguments('-D_POSIX_C_SOURCE=200809L', '-D_DEFAULT_SOURCE',
  language: 'c')
# Vectorisation of the descriptor-distance loops; the code stays portable C.
add_project_arguments(cc.get_supported_arguments(['-O3', '-ffp-contract=fast', '-fopenmp-simd']),
  language: 'c')

if get_option('fuzz')
  # Coverage for libFuzzer in every object; the harnesses link the runtime.
  add_project_arguments('-fsanitize=fuzzer-no-link', language: 'c')
endif

m_dep = cc.find_library('m', required: false)
thread_dep = dependency('threads')
png_dep = dependency('libpng')
cairo_dep = dependency('cairo')
gif_dep = cc.find_library('gif', has_headers: ['gif_lib.h'])
netpbm_dep = cc.find_library('netpbm', has_headers: ['netpbm/pgm.h'])
jpeg_dep = dependency('libjpeg')
# 4.5 for the per-file error handlers (TIFFOpenOptionsSetErrorHandlerExtR).
tiff_dep = dependency('libtiff-4', version: '>=4.5')
webp_dep = dependency('libwebp')
# stb_image, for BMP only (core/image.c says why).
stb_dep = dependency('stb')
image_deps = [png_dep, gif_dep, netpbm_dep, jpeg_dep, tiff_dep, webp_dep, stb_dep]
# gsc-serve's HTTP server.
microhttpd_dep = dependency('libmicrohttpd')

subdir('core')
subdir('gen')
subdir('index')
subdir('cli')
subdir('man')
subdir('completion')
subdir('python')
subdir('bench')
subdir('tests')
subdir('tests/fuzz')
